#!/usr/bin/env python3
"""PyBullet recipe: a terraingen terrain as static PyBullet bodies, no files written.

- the ground (every ground solid: boxes, ramps, rough patches) is one static concave triangle
  mesh, ``GEOM_MESH`` with ``GEOM_FORCE_CONCAVE_TRIMESH`` (Bullet's static BVH triangle mesh;
  without the flag Bullet would take the convex hull);
- each overhang (a rotated box) is a ``GEOM_BOX`` with its half extents and orientation
  (PyBullet quaternions are x y z w; ours are w x y z).

Run it to drop a few spheres on the spawn sites and print where they come to rest::

    python examples/pybullet_recipe.py --seed 3

Tested by ``python/tests/test_adapters.py::test_pybullet_recipe_drops_rest_on_heightmap``.
The alternative with files: ``terraingen --formats urdf`` and ``p.loadURDF("S.urdf",
useFixedBase=True)`` (collision ``concave="yes"``).
"""

from __future__ import annotations

import argparse

import numpy as np


def load_terrain(p, terrain, client: int = 0) -> list[int]:
    """Adds ``terrain`` to the PyBullet physics client ``client`` (``p`` is the ``pybullet``
    module); returns the new body ids: the ground first, then one per overhang."""
    bodies = []
    vertices, faces = terrain.mesh("ground")
    shape = p.createCollisionShape(
        p.GEOM_MESH, vertices=np.asarray(vertices, dtype=np.float64).tolist(),
        indices=np.asarray(faces, dtype=np.int64).ravel().tolist(),
        flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=client)
    bodies.append(p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape,
                                    physicsClientId=client))
    boxes = terrain.solids()["boxes"]
    for row in boxes[boxes["tag"] == 1]:  # overhangs (tag 1); ground boxes are in the mesh
        w, x, y, z = (float(v) for v in row["quat"])
        shape = p.createCollisionShape(p.GEOM_BOX, halfExtents=row["half_extents"].tolist(),
                                       physicsClientId=client)
        bodies.append(p.createMultiBody(baseMass=0, baseCollisionShapeIndex=shape,
                                        basePosition=row["center"].tolist(),
                                        baseOrientation=[x, y, z, w], physicsClientId=client))
    return bodies


def drop_spheres(p, points, radius: float = 0.05, seconds: float = 2.0, client: int = 0):
    """Drops spheres of ``radius`` with their bottom 0.2 m above each ``(x, y, z_surface)``
    point, simulates ``seconds`` at 240 Hz and returns their final centres."""
    shape = p.createCollisionShape(p.GEOM_SPHERE, radius=radius, physicsClientId=client)
    ids = []
    for x, y, z in points:
        b = p.createMultiBody(baseMass=0.1, baseCollisionShapeIndex=shape,
                              basePosition=[float(x), float(y), float(z) + radius + 0.2],
                              physicsClientId=client)
        p.changeDynamics(b, -1, lateralFriction=1.0, rollingFriction=0.01,
                         spinningFriction=0.01, physicsClientId=client)
        ids.append(b)
    p.setGravity(0, 0, -9.81, physicsClientId=client)
    for _ in range(int(seconds * 240)):
        p.stepSimulation(physicsClientId=client)
    return np.array([p.getBasePositionAndOrientation(b, physicsClientId=client)[0]
                     for b in ids])


def main() -> None:
    import pybullet as p

    import terraingen

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seed", type=int, default=3)
    args = ap.parse_args()
    terrain = terraingen.generate(seed=args.seed, grid=(6, 5))
    client = p.connect(p.DIRECT)
    load_terrain(p, terrain, client)
    spawns = np.asarray(terrain.spawns, dtype=np.float64)
    rest = drop_spheres(p, spawns, client=client)
    for s, r in zip(spawns, rest):
        print(f"spawn ({s[0]:.2f}, {s[1]:.2f}) ground {s[2]:+.4f}  sphere bottom "
              f"{r[2] - 0.05:+.4f}")
    p.disconnect(client)


if __name__ == "__main__":
    main()
