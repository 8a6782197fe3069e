#!/usr/bin/env python3
"""Genesis recipe (genesis-world 1.4.5): a terraingen terrain in a Genesis scene.

NOT TESTED HERE: ``pip install genesis-world`` pulls in some forty packages (vtk, pymeshlab,
opencv, numba, libigl, coacd, the quadrants compiler, ...), too heavy for this project's shared
machines; the API used below was read from the 1.4.5 wheel (``genesis/options/morphs.py``,
``genesis/utils/terrain.py``, ``genesis/utils/mjcf.py``).

Two parts, both exact where Genesis allows:

- the ground as ``gs.morphs.Terrain(height_field=...)``: Genesis's heightfield terrain, indexed
  ``[x, y]``, heights ``height_field * vertical_scale``, vertex ``(i, j)`` at
  ``pos + (i, j) * horizontal_scale``. Our heightmap is ``a[iy][ix]`` sampled at cell centres,
  so it is transposed and the terrain shifted by half a cell. A heightfield cannot hold
  overhangs, which is why they come separately:
- each overhang (a rotated box) as a fixed ``gs.morphs.Box`` (``size`` is the full size,
  ``quat`` w x y z like ours).

Why not the other formats: ``gs.morphs.MJCF`` on our ``S.xml`` keeps boxes and convex ramp
meshes but drops ``hfield`` geoms ("Unsupported MJCF geom type"), losing the rough patches; a
``gs.morphs.Mesh`` of ``S.obj`` is either convexified (``convexify=True``: convex pieces by
CoACD, wrong under overhangs) or collided through a signed distance field of the whole
terrain (``convexify=False``), slow and approximate at 40 m. For a terrain without rough
patches, ``gs.morphs.MJCF(file="S.xml")`` is exact.
"""

from __future__ import annotations

import numpy as np


def add_terrain(gs, scene, terrain, resolution: float = 0.05, vertical_scale: float = 1e-3):
    """Adds ``terrain`` to the Genesis ``scene`` (``gs`` is the ``genesis`` module); returns
    the ground entity and the overhang entities."""
    hm = np.asarray(terrain.heightmap(resolution), dtype=np.float64)
    ground = scene.add_entity(gs.morphs.Terrain(
        pos=(resolution / 2, resolution / 2, 0.0),
        horizontal_scale=resolution,
        vertical_scale=vertical_scale,
        height_field=hm.T / vertical_scale,
    ))
    overhangs = []
    boxes = terrain.solids()["boxes"]
    for row in boxes[boxes["tag"] == 1]:
        overhangs.append(scene.add_entity(gs.morphs.Box(
            pos=tuple(float(v) for v in row["center"]),
            size=tuple(2.0 * float(v) for v in row["half_extents"]),
            quat=tuple(float(v) for v in row["quat"]),
            fixed=True,
        )))
    return ground, overhangs


def main() -> None:
    import genesis as gs

    import terraingen

    gs.init(backend=gs.cpu)
    scene = gs.Scene(show_viewer=False)
    terrain = terraingen.generate(seed=3, grid=(6, 5))
    add_terrain(gs, scene, terrain)
    x, y, z = (float(v) for v in np.asarray(terrain.spawns)[0])
    ball = scene.add_entity(gs.morphs.Sphere(pos=(x, y, z + 0.3), radius=0.05))
    scene.build()
    for _ in range(500):
        scene.step()
    print("sphere rests at", ball.get_pos(), "ground", z)


if __name__ == "__main__":
    main()
