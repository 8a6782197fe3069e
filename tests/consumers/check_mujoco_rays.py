#!/usr/bin/env python3
"""Casts MuJoCo's mj_ray straight down at every raster cell centre of a terraingen MJCF model.

Usage: check_mujoco_rays.py SPEC.json

SPEC:
  {"mjcf": "terrain.xml",     # path: absolute, or relative to the SPEC file's folder
   "tops": "tops.npy",        # float32 [ny, nx]: the highest surface (ground or overhang top)
                              # at x = (ix + 0.5) res, y = (iy + 0.5) res, from terraingen's
                              # solids; NaN where there is none
   "resolution": 0.05,
   "tol": 1e-4}               # allowed |hit z - top|, metres

Each ray starts 1 m above the highest top and points down (static geoms only, all groups).
A ray misses when it hits nothing where a top exists, hits something where none exists, or hits
further than tol from the top (a lower face, as MuJoCo did on the vertical face two ramp-corner
prisms shared before the MJCF wrote ramp corners as heightfield cells). Exits 0 if no ray misses, 1 naming the count and the first misses otherwise.
Needs the mujoco and numpy Python packages.
"""

import json
import os
import sys
import time

from _consumer import fail


def main(argv):
    if len(argv) != 2:
        fail("usage: check_mujoco_rays.py SPEC.json")
    try:
        import mujoco
        import numpy as np
    except ImportError as e:
        fail(f"the mujoco and numpy Python packages are needed: {e}")
    with open(argv[1], encoding="utf-8") as f:
        spec = json.load(f)
    base = os.path.dirname(os.path.abspath(argv[1]))
    at = lambda p: p if os.path.isabs(p) else os.path.join(base, p)
    model = mujoco.MjModel.from_xml_path(at(spec["mjcf"]))
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    tops = np.load(at(spec["tops"]))
    res, tol = float(spec["resolution"]), float(spec["tol"])
    start = float(np.nanmax(tops)) + 1.0
    down = np.array([0.0, 0.0, -1.0])
    geom = np.zeros(1, np.int32)
    misses = []
    t = time.perf_counter()
    ny, nx = tops.shape
    for iy in range(ny):
        for ix in range(nx):
            p = np.array([(ix + 0.5) * res, (iy + 0.5) * res, start])
            d = mujoco.mj_ray(model, data, p, down, None, 1, -1, geom)
            want = float(tops[iy, ix])
            got = start - d if d >= 0 else None
            if np.isnan(want):
                ok = got is None
            else:
                ok = got is not None and abs(got - want) <= tol
            if not ok:
                misses.append((ix, iy, want, got, int(geom[0]) if got is not None else None))
    print(f"{nx * ny} rays in {time.perf_counter() - t:.1f} s, {len(misses)} misses "
          f"({model.ngeom} geoms)")
    if misses:
        shown = "; ".join(f"cell ({ix}, {iy}): top {w}, hit {g} (geom {k})"
                          for ix, iy, w, g, k in misses[:5])
        fail(f"{len(misses)} of {nx * ny} rays miss the surface: {shown}")


if __name__ == "__main__":
    main(sys.argv)
