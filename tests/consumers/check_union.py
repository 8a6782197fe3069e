"""trimesh finds terraingen's union mesh a closed volume, and numpy reads its signed distance
field as the metadata documents it, agreeing with trimesh's own inside tests and distances.

Loaded as the README says: without merging vertices by position (`process=False`).

Usage: check_union.py SPEC.json with {"meta": path, "dir": folder, "bounds": [[x,y,z],[x,y,z]],
"samples": n}; exits 1 on any mismatch. Needs trimesh with rtree (its proximity queries).
"""
import os

import numpy as np
import trimesh

from _consumer import fail, spec_and_meta


spec, meta = spec_and_meta()
d = spec["dir"]
names = [f["path"] for f in meta["files"] if f["path"].endswith("_union.obj")]
if len(names) != 1:
    fail(f"metadata lists {names} as the union mesh")
# process=False keeps the file's vertices: where solids meet only along an edge or at a corner
# the union is pinched, and a closed 2-manifold keeps the two sheets' vertices apart there at
# the same position (trimesh's default loading merges them and then sees 4 faces on an edge)
union = trimesh.load(os.path.join(d, names[0]), force="mesh", process=False)
pinched = len(union.vertices) - len(np.unique(union.vertices, axis=0))
for prop in ("is_watertight", "is_winding_consistent", "is_volume"):
    if not getattr(union, prop):
        fail(f"union: {prop} is False")
if union.volume <= 0:
    fail(f"union: volume {union.volume}")
lo, hi = np.array(spec["bounds"])
if not (np.allclose(union.bounds[0], lo, atol=1e-4) and np.allclose(union.bounds[1], hi, atol=1e-4)):
    fail(f"union bounds {union.bounds.tolist()}, terrain bounds {[lo.tolist(), hi.tolist()]}")
print(f"union: {len(union.vertices)} vertices ({pinched} at a pinch point beside another), "
      f"{len(union.faces)} faces, watertight, volume {union.volume:.3f} m^3")

info, vinfo = meta["sdf"], meta["voxels"]
sdf = np.load(os.path.join(d, info["npy"]))
vox = np.load(os.path.join(d, vinfo["npy"]))
if sdf.dtype != np.float32 or list(sdf.shape) != info["shape"] or sdf.shape != vox.shape:
    fail(f"sdf: {sdf.dtype} {sdf.shape}, metadata {info['dtype']} {info['shape']}, voxels {vox.shape}")
if not np.isfinite(sdf).all():
    fail("sdf: non-finite values")
# the sign bit: a cell centre on the surface of a solid is occupied and holds -0.0
wrong = np.signbit(sdf) != (vox > 0)
if wrong.any():
    fail(f"sdf: {int(wrong.sum())} cells whose sign disagrees with the voxels")
print(f"sdf: float32 {sdf.shape}, sign bit set exactly on the occupied voxels "
      f"({int((sdf == 0).sum())} centres on the surface)")

# a sample of cell centres, half of them near the surface, checked against trimesh
rng = np.random.default_rng(0)
n = spec["samples"]
near = np.argwhere(np.abs(sdf) < 2 * info["voxel_size"])
anywhere = np.argwhere(np.ones(sdf.shape, bool))
idx = np.concatenate([near[rng.choice(len(near), n // 2)], anywhere[rng.choice(len(anywhere), n - n // 2)]])
points = np.asarray(info["origin"]) + (idx + 0.5) * info["voxel_size"]
ours = sdf[tuple(idx.T)]
theirs = -trimesh.proximity.signed_distance(union, points)  # trimesh: positive inside
err = np.abs(np.abs(ours) - np.abs(theirs))
if err.max() > 1e-4:
    k = int(err.argmax())
    fail(f"sdf at {points[k].tolist()}: {ours[k]}, trimesh's distance {theirs[k]}")
clear = np.abs(ours) > 1e-4  # points on the surface are inside or not by rounding
inside = union.contains(points[clear])
if (inside != (ours[clear] < 0)).any():
    k = int(np.argmax(inside != (ours[clear] < 0)))
    fail(f"trimesh says inside={inside[k]} at {points[clear][k].tolist()}, sdf {ours[clear][k]}")
print(f"{n} cells: |sdf| within {err.max():.1e} m of trimesh's distance to the union, "
      f"inside/outside as trimesh's contains for the {int(clear.sum())} off the surface")
