#!/usr/bin/env python3
"""Open terraingen's USDA export with OpenUSD (usd-core, module pxr) and check it against a spec.

Usage: check_usd.py SPEC.json

SPEC is
    {"usda": path,
     "ground": {"vertices": n, "triangles": m},
     "overhangs": {"vertices": n, "triangles": m},
     "bounds": [[minx, miny, minz], [maxx, maxy, maxz]]}   # optional; metres, Z up

Checks: the stage opens; up axis Z, metersPerUnit 1, default prim /World; /World/ground and
/World/overhangs are UsdGeom.Mesh prims with UsdPhysics.CollisionAPI and MeshCollisionAPI
applied, physics:approximation "none" and collision enabled; point and face counts match
the spec, every face is a triangle and the topology is valid; the authored extent equals
the one UsdGeom computes; orientation rightHanded with a positive enclosed volume (faces
counter-clockwise seen from outside); the union of the points' bounds equals "bounds" if
given. Relative paths are taken from SPEC's folder. Prints one line per mesh; on any
mismatch prints every problem to stderr and exits 1 (2 for a bad command line or spec).
"""

import json
import os
import sys

import numpy as np
from pxr import Tf, Usd, UsdGeom, UsdPhysics

OBJECTS = ("ground", "overhangs")


def close(a, b):
    """Equal up to float32 rounding (the file holds f32 values, the spec JSON decimals)."""
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6, atol=1e-6)


def check_mesh(stage, name, want, problems):
    """Checks /World/<name>; returns its points as an (n, 3) array (None if unusable)."""
    path = f"/World/{name}"
    prim = stage.GetPrimAtPath(path)
    if not prim or not prim.IsValid():
        problems.append(f"{path}: no such prim")
        return None
    if not prim.IsA(UsdGeom.Mesh):
        problems.append(f"{path}: type {prim.GetTypeName()!r}, expected Mesh")
        return None
    for api in (UsdPhysics.CollisionAPI, UsdPhysics.MeshCollisionAPI):
        if not prim.HasAPI(api):
            problems.append(f"{path}: {api.__name__} not applied")
    approx = UsdPhysics.MeshCollisionAPI(prim).GetApproximationAttr().Get()
    if approx != "none":
        problems.append(f"{path}: physics:approximation {approx!r}, expected 'none'")
    if not UsdPhysics.CollisionAPI(prim).GetCollisionEnabledAttr().Get():
        problems.append(f"{path}: physics:collisionEnabled is not true")

    mesh = UsdGeom.Mesh(prim)
    points = np.asarray(mesh.GetPointsAttr().Get() or [], float).reshape(-1, 3)
    counts = np.asarray(mesh.GetFaceVertexCountsAttr().Get() or [], int)
    indices = np.asarray(mesh.GetFaceVertexIndicesAttr().Get() or [], int)
    if len(points) != want["vertices"]:
        problems.append(f"{path}: {len(points)} points, expected {want['vertices']}")
    if len(counts) != want["triangles"]:
        problems.append(f"{path}: {len(counts)} faces, expected {want['triangles']}")
    if np.any(counts != 3):
        problems.append(f"{path}: faces that are not triangles")
    if len(indices) != counts.sum():
        problems.append(f"{path}: {len(indices)} face vertex indices for {counts.sum()} corners")
    ok, why = UsdGeom.Mesh.ValidateTopology(
        mesh.GetFaceVertexIndicesAttr().Get() or [],
        mesh.GetFaceVertexCountsAttr().Get() or [],
        len(points),
    )
    if not ok:
        problems.append(f"{path}: invalid topology: {why}")
    orientation = mesh.GetOrientationAttr().Get()
    if orientation != UsdGeom.Tokens.rightHanded:
        problems.append(f"{path}: orientation {orientation!r}, expected rightHanded")
    scheme = mesh.GetSubdivisionSchemeAttr().Get()
    if scheme != UsdGeom.Tokens.none:
        problems.append(f"{path}: subdivisionScheme {scheme!r}, expected none")

    extent = mesh.GetExtentAttr().Get()
    if len(points):
        computed = UsdGeom.PointBased.ComputeExtent(mesh.GetPointsAttr().Get())
        if extent is None or not close(extent, computed):
            problems.append(f"{path}: extent {extent}, UsdGeom computes {computed}")
        if ok and np.all(counts == 3):
            tri = points[indices.reshape(-1, 3)]
            volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6
            if not volume > 0:
                problems.append(
                    f"{path}: enclosed volume {volume:.6g} <= 0: faces not counter-clockwise "
                    "seen from outside"
                )
    return points


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        with open(argv[1]) as f:
            spec = json.load(f)
        path = os.path.join(os.path.dirname(os.path.abspath(argv[1])), spec["usda"])
        wants = {name: spec[name] for name in OBJECTS}
        for want in wants.values():
            int(want["vertices"]), int(want["triangles"])
        bounds = spec.get("bounds")
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"bad spec {argv[1]}: {e!r}", file=sys.stderr)
        return 2

    problems = []
    try:
        stage = Usd.Stage.Open(path) if os.path.isfile(path) else None
    except Tf.ErrorException as e:
        print(f"mismatch: USD cannot open {path}: {str(e).strip()}", file=sys.stderr)
        return 1
    if stage is None:
        print(f"mismatch: no USD stage at {path}", file=sys.stderr)
        return 1
    up = UsdGeom.GetStageUpAxis(stage)
    if up != UsdGeom.Tokens.z:
        problems.append(f"stage up axis {up!r}, expected 'Z'")
    mpu = UsdGeom.GetStageMetersPerUnit(stage)
    if mpu != 1.0:
        problems.append(f"stage metersPerUnit {mpu}, expected 1")
    default = stage.GetDefaultPrim()
    if not default or default.GetPath() != "/World":
        problems.append(f"default prim {default.GetPath() if default else None}, expected /World")

    all_points = []
    for name in OBJECTS:
        before = len(problems)
        points = check_mesh(stage, name, wants[name], problems)
        if points is not None:
            all_points.append(points)
        status = "ok" if len(problems) == before else "FAIL"
        n = "?" if points is None else len(points)
        print(f"{status} usda /World/{name}: {n} points, {wants[name]['triangles']} faces expected")
    if bounds is not None:
        pts = np.concatenate(all_points) if all_points else np.zeros((0, 3))
        if len(pts) == 0:
            problems.append("bounds given but the meshes have no points")
        else:
            got = [pts.min(axis=0), pts.max(axis=0)]
            if not close(got, bounds):
                problems.append(f"points' bounds {np.asarray(got).tolist()}, expected {bounds}")

    if problems:
        for p in problems:
            print(f"mismatch: {p}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
