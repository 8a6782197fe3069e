"""numpy and Pillow read terraingen's rasters as its metadata documents them.

Usage: check_rasters.py SPEC.json with {"meta": path, "dir": folder, "cells": [{"ix", "iy",
"floor", "clearance" (number or "inf")}]}; exits 1 on any mismatch.
"""
import math
import os

import numpy as np
from PIL import Image

from _consumer import fail, spec_and_meta


spec, meta = spec_and_meta()
d = spec["dir"]
hm, cl, vx = meta["heightmap"], meta["clearance"], meta["voxels"]

h = np.load(os.path.join(d, hm["npy"]))
c = np.load(os.path.join(d, cl["npy"]))
v = np.load(os.path.join(d, vx["npy"]))
for name, arr, info, dtype in [("heightmap", h, hm, np.float32), ("clearance", c, cl, np.float32), ("voxels", v, vx, np.uint8)]:
    if arr.dtype != dtype or list(arr.shape) != info["shape"]:
        fail(f"{name}: dtype {arr.dtype} shape {arr.shape}, metadata says {info['dtype']} {info['shape']}")
    print(f"{name}: {arr.dtype} {arr.shape} ok")

for cell in spec["cells"]:
    ix, iy = cell["ix"], cell["iy"]
    if h[iy, ix] != np.float32(cell["floor"]):
        fail(f"heightmap[{iy},{ix}] = {h[iy, ix]}, expected {cell['floor']}")
    want = math.inf if cell["clearance"] == "inf" else cell["clearance"]
    if c[iy, ix] != np.float32(want):
        fail(f"clearance[{iy},{ix}] = {c[iy, ix]}, expected {want}")
print(f"{len(spec['cells'])} cells match")

# the 16-bit PNG, north up: image row 0 is the maximum y
img = np.array(Image.open(os.path.join(d, hm["png"])))
if img.dtype != np.uint16 or img.shape != h.shape:
    fail(f"png: {img.dtype} {img.shape}")
decoded = hm["png_offset"] + img.astype(np.float64)[::-1, :] * hm["png_scale"]
err = np.abs(decoded - h).max()
if err > hm["png_scale"]:
    fail(f"png decodes to the heightmap within {err} m, more than one step {hm['png_scale']}")
print(f"png: uint16 {img.shape}, decodes within {err:.2e} m")

# voxels: solid below the floor, free above the highest solid, consistent with the heightmap
size, origin = vx["voxel_size"], vx["origin"]
nx, ny, nz = v.shape
res = hm["resolution"]
checked = 0
for ix in range(0, nx, 37):
    for iy in range(0, ny, 41):
        x, y = origin[0] + (ix + 0.5) * size, origin[1] + (iy + 0.5) * size
        floor = h[min(int(y / res), h.shape[0] - 1), min(int(x / res), h.shape[1] - 1)]
        top = c[min(int(y / res), h.shape[0] - 1), min(int(x / res), h.shape[1] - 1)]
        for iz in range(nz):
            z = origin[2] + (iz + 0.5) * size
            if z < floor - 0.06 and v[ix, iy, iz] != 1:
                fail(f"voxel {ix},{iy},{iz} at z={z:.2f} below the floor {floor:.2f} is empty")
            if floor + 0.06 < z < floor + top - 0.06 and v[ix, iy, iz] != 0:
                fail(f"voxel {ix},{iy},{iz} at z={z:.2f} in free space above {floor:.2f} is occupied")
        checked += 1
if v.sum() != vx["occupied"]:
    fail(f"{v.sum()} occupied voxels, metadata says {vx['occupied']}")
print(f"voxels: {checked} columns consistent with the heightmap and clearance; {vx['occupied']} occupied")
