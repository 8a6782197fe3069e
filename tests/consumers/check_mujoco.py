#!/usr/bin/env python3
"""Checks a terraingen MJCF file in real MuJoCo by dropping spheres on it.

Usage: check_mujoco.py SPEC.json

SPEC:
  {"mjcf": "terrain.xml",              # path: absolute, or relative to the SPEC file's folder
                                        # (else to the working folder)
   "radius": 0.05,                      # sphere radius, metres
   "geoms": 1896,                       # optional: geoms the terrain file must have
   "seconds": 2.0,                      # optional: simulated time
   "drops": [{"label": "box top", "x": 1.0, "y": 2.0,
              "z_expected": 0.3,        # height of the surface the sphere should rest on
              "tol": 0.005}]}           # allowed error of the sphere's final centre height

The terrain is loaded with mujoco.MjSpec.from_file; each drop adds a body with a free joint and
a sphere geom, released at rest with its centre at (x, y, z_expected + radius + 0.2). After the
simulation each sphere must have its centre within tol of z_expected + radius, must have moved
less than max(2 tol, radius / 5) horizontally and must be at rest. The spheres use condim 6 with
rolling and torsional friction, so a sphere also stays where it lands on a gentle slope (the
caller still picks flat spots where it wants a strict check); the model's friction cone is set
to elliptic with 20 no-slip iterations, which stops the slow creep of soft contacts. The script also checks that the
model compiles, the terrain's geom count (if given) and that no mesh face has an area below
1e-14 (MuJoCo's mjMINVAL), from the compiled model's mesh arrays.

Prints a table; exits 0 if every check passes, 1 with a message naming each failure otherwise.
Needs the mujoco and numpy Python packages.
"""

import json
import os
import sys
import time

from _consumer import fail

DROP_HEIGHT = 0.2  # gap between the sphere's bottom and the expected surface at release
MIN_FACE_AREA = 1e-14  # MuJoCo's mjMINVAL
REST_SPEED = 1e-3  # m/s: a sphere slower than this is at rest


def main(argv):
    if len(argv) != 2:
        fail("usage: check_mujoco.py SPEC.json")
    try:
        import mujoco
        import numpy as np
    except ImportError as e:
        fail(f"the mujoco and numpy Python packages are needed: {e}")
    spec_path = argv[1]
    try:
        with open(spec_path, encoding="utf-8") as f:
            spec = json.load(f)
        mjcf = spec["mjcf"]
        radius = float(spec["radius"])
        drops = spec["drops"]
    except (OSError, ValueError, KeyError, TypeError) as e:
        fail(f"cannot read the spec {spec_path}: {e!r}")
    if not os.path.isabs(mjcf):
        beside = os.path.join(os.path.dirname(os.path.abspath(spec_path)), mjcf)
        mjcf = beside if os.path.exists(beside) or not os.path.exists(mjcf) else mjcf
    seconds = float(spec.get("seconds", 2.0))
    failures = []

    t0 = time.perf_counter()
    try:
        terrain = mujoco.MjSpec.from_file(mjcf)
        t1 = time.perf_counter()
        alone = terrain.compile()
    except Exception as e:  # MuJoCo raises ValueError with its compiler message
        fail(f"{mjcf} does not load or compile: {e}")
    t2 = time.perf_counter()
    print(f"{mjcf}: parsed in {t1 - t0:.3f} s, compiled in {t2 - t1:.3f} s; "
          f"{alone.ngeom} geoms, {alone.nmesh} meshes, {alone.nhfield} hfields")
    if "geoms" in spec and alone.ngeom != int(spec["geoms"]):
        failures.append(f"the terrain has {alone.ngeom} geoms, expected {spec['geoms']}")
    if alone.nbody != 1 or alone.nv != 0:
        failures.append(f"the terrain is not static: {alone.nbody} bodies, {alone.nv} dofs")

    # mesh faces, in the compiled (centred, aligned) mesh frames
    small = 0
    smallest = float("inf")
    for m in range(alone.nmesh):
        vadr, fadr, fnum = alone.mesh_vertadr[m], alone.mesh_faceadr[m], alone.mesh_facenum[m]
        faces = alone.mesh_face[fadr:fadr + fnum].astype(np.int64) + vadr
        v = alone.mesh_vert.astype(np.float64)
        a, b, c = v[faces[:, 0]], v[faces[:, 1]], v[faces[:, 2]]
        area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
        if len(area):
            smallest = min(smallest, float(area.min()))
            small += int((area < MIN_FACE_AREA).sum())
    if small:
        failures.append(f"{small} mesh faces have an area below {MIN_FACE_AREA}")
    if alone.nmesh:
        print(f"smallest mesh face: {smallest:.3g} m^2")

    # the drops; an elliptic friction cone with no-slip iterations keeps a sphere from creeping
    # on a slope (MuJoCo's soft contacts otherwise let it slide slowly)
    terrain.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    terrain.option.noslip_iterations = 20
    for k, d in enumerate(drops):
        body = terrain.worldbody.add_body(
            name=f"drop_{k}",
            pos=[float(d["x"]), float(d["y"]), float(d["z_expected"]) + radius + DROP_HEIGHT])
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[radius, 0, 0],
                      condim=6, friction=[1.0, 0.05, 0.05])
    try:
        model = terrain.compile()
    except Exception as e:
        fail(f"the terrain with the drop spheres does not compile: {e}")
    data = mujoco.MjData(model)
    t3 = time.perf_counter()
    steps = int(round(seconds / model.opt.timestep))
    mujoco.mj_step(model, data, nstep=steps)
    t4 = time.perf_counter()
    print(f"simulated {steps} steps ({seconds} s) in {t4 - t3:.2f} s")

    header = f"{'drop':<28} {'x':>8} {'y':>8} {'z want':>8} {'z got':>8} {'err':>9} " \
             f"{'moved':>7} {'speed':>8}  result"
    print(header)
    print("-" * len(header))
    for k, d in enumerate(drops):
        b = model.body(f"drop_{k}")
        qadr = model.jnt_qposadr[b.jntadr[0]]
        dadr = model.jnt_dofadr[b.jntadr[0]]
        pos = data.qpos[qadr:qadr + 3]
        speed = float(np.linalg.norm(data.qvel[dadr:dadr + 3]))
        want = float(d["z_expected"]) + radius
        tol = float(d["tol"])
        err = float(pos[2]) - want
        moved = float(np.hypot(pos[0] - float(d["x"]), pos[1] - float(d["y"])))
        problems = []
        if not np.all(np.isfinite(pos)):
            problems.append("diverged")
        if abs(err) > tol:
            problems.append(f"height off by {err:+.4f} m (tol {tol})")
        if moved > max(2 * tol, radius / 5):
            problems.append(f"rolled {moved:.3f} m")
        if speed > REST_SPEED:
            problems.append(f"still moving at {speed:.4f} m/s")
        label = str(d.get("label", k))
        print(f"{label[:28]:<28} {float(d['x']):8.3f} {float(d['y']):8.3f} {want - radius:8.4f} "
              f"{float(pos[2]) - radius:8.4f} {err:+9.5f} {moved:7.4f} {speed:8.5f}  "
              f"{'ok' if not problems else 'FAIL'}")
        failures.extend(f"drop {label!r} at ({d['x']}, {d['y']}): {p}" for p in problems)

    if failures:
        for f in failures:
            print(f"FAIL: {f}", file=sys.stderr)
        sys.exit(1)
    print(f"ok: {len(drops)} drops")


if __name__ == "__main__":
    main(sys.argv)
