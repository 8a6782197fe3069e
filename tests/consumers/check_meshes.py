#!/usr/bin/env python3
"""Load terraingen's OBJ, STL, PLY and GLB exports with trimesh and check them against a spec.

Usage: check_meshes.py SPEC.json

SPEC is
    {"files": {"obj": path, "stl": path, "ply": path, "glb": path},   # any subset
     "ground": {"vertices": n, "triangles": m},
     "overhangs": {"vertices": n, "triangles": m},
     "bounds": [[minx, miny, minz], [maxx, maxy, maxz]]}              # metres, Z up

Everything is loaded with process=False, so trimesh neither merges nor reorders vertices.
Per format:
  obj  one geometry per object (split_objects=True, group_material=False); per-object
       vertex and face counts; bounds.
  stl  total face count; 3 vertices per face (a soup); unique positions <= our vertex
       count; bounds.
  ply  total vertex and face counts; bounds.
  glb  loaded as a Scene: geometry named ground / overhangs (an empty mesh is left out of
       the file) with per-object counts; the scene graph maps data +Z to glTF +Y; world
       bounds equal the spec's bounds turned Y up: (x, y, z) -> (x, z, -y).
Relative paths are taken from SPEC's folder. Prints one line per file; on any mismatch prints every problem to stderr and exits 1
(2 for a bad command line or spec).
"""

import json
import os
import sys

import numpy as np
import trimesh

OBJECTS = ("ground", "overhangs")


def close(a, b):
    """Equal up to float32 rounding (the files hold f32, the spec's JSON decimals)."""
    return np.allclose(np.asarray(a, float), np.asarray(b, float), rtol=1e-6, atol=1e-6)


def fmt_bounds(b):
    b = np.asarray(b, float)
    return "[" + ", ".join("(" + ", ".join(f"{x:.6g}" for x in row) + ")" for row in b) + "]"


class Checker:
    def __init__(self, spec):
        self.spec = spec
        self.problems = []
        self.counts = {name: spec[name] for name in OBJECTS}
        self.total_vertices = sum(c["vertices"] for c in self.counts.values())
        self.total_faces = sum(c["triangles"] for c in self.counts.values())
        self.bounds = np.asarray(spec["bounds"], float)

    def expect(self, what, got, want):
        if got != want:
            self.problems.append(f"{what}: got {got}, expected {want}")
            return False
        return True

    def expect_bounds(self, what, got, want):
        if got is None or not close(got, want):
            self.problems.append(
                f"{what}: bounds {fmt_bounds(got) if got is not None else None}, "
                f"expected {fmt_bounds(want)}"
            )
            return False
        return True

    def objects(self, fmt, geometry):
        """Per-object counts for formats that keep objects. Returns a summary string."""
        names = set(geometry)
        wanted = {n for n in OBJECTS if self.counts[n]["triangles"] > 0}
        # an empty mesh may be written as an empty object or left out
        extra = names - set(OBJECTS)
        if extra:
            self.problems.append(f"{fmt}: unexpected geometry {sorted(extra)}")
        missing = wanted - names
        if missing:
            self.problems.append(f"{fmt}: missing geometry {sorted(missing)}")
        parts = []
        for n in OBJECTS:
            if n not in geometry:
                parts.append(f"{n} absent")
                continue
            g = geometry[n]
            self.expect(f"{fmt} {n} faces", len(g.faces), self.counts[n]["triangles"])
            self.expect(f"{fmt} {n} vertices", len(g.vertices), self.counts[n]["vertices"])
            parts.append(f"{n} {len(g.vertices)} v / {len(g.faces)} f")
        return ", ".join(parts)

    def check_obj(self, path):
        scene = trimesh.load(
            path,
            file_type="obj",
            force="scene",
            process=False,
            split_objects=True,
            group_material=False,
        )
        summary = self.objects("obj", scene.geometry)
        self.expect_bounds("obj", scene.bounds, self.bounds)
        return summary

    def check_stl(self, path):
        with open(path, "rb") as f:
            head = f.read(80)
        if head.startswith(b"solid"):
            self.problems.append("stl: binary header starts with 'solid' (read as ASCII)")
        mesh = trimesh.load(path, file_type="stl", force="mesh", process=False)
        faces = len(mesh.faces)
        self.expect("stl faces", faces, self.total_faces)
        self.expect("stl vertices (3 per face)", len(mesh.vertices), 3 * faces)
        unique = len(np.unique(np.asarray(mesh.vertices), axis=0)) if faces else 0
        if unique > self.total_vertices:
            self.problems.append(
                f"stl: {unique} distinct vertex positions, more than our {self.total_vertices}"
            )
        if faces:
            self.expect_bounds("stl", mesh.bounds, self.bounds)
        return f"{faces} f, {unique} distinct positions"

    def check_ply(self, path):
        mesh = trimesh.load(path, file_type="ply", force="mesh", process=False)
        self.expect("ply vertices", len(mesh.vertices), self.total_vertices)
        self.expect("ply faces", len(mesh.faces), self.total_faces)
        if len(mesh.vertices):
            self.expect_bounds("ply", mesh.bounds, self.bounds)
        return f"{len(mesh.vertices)} v / {len(mesh.faces)} f"

    def check_glb(self, path):
        scene = trimesh.load(path, file_type="glb", force="scene", process=False)
        summary = self.objects("glb", scene.geometry)
        for n in OBJECTS:
            if n not in scene.geometry:
                continue
            # the world transform of the node drawing this geometry
            nodes = scene.graph.geometry_nodes.get(n, [])
            if len(nodes) != 1:
                self.problems.append(f"glb: geometry {n} drawn by nodes {nodes}, expected one")
                continue
            matrix, _ = scene.graph[nodes[0]]
            up = np.asarray(matrix)[:3, :3] @ np.array([0.0, 0.0, 1.0])
            if not close(up, [0.0, 1.0, 0.0]):
                self.problems.append(f"glb: {n} node maps data +Z to {up}, expected +Y")
        if scene.geometry:
            (x0, y0, z0), (x1, y1, z1) = self.bounds
            y_up = np.array([[x0, z0, -y1], [x1, z1, -y0]])
            self.expect_bounds("glb (world, Y up)", scene.bounds, y_up)
        return summary

    def run(self, files):
        for fmt, path in files.items():
            check = getattr(self, f"check_{fmt}", None)
            if check is None:
                self.problems.append(f"unknown format {fmt!r} in spec")
                continue
            before = len(self.problems)
            if not os.path.isfile(path):
                self.problems.append(f"{fmt}: no file at {path}")
                print(f"FAIL {fmt} {path}: missing")
                continue
            try:
                summary = check(path)
            except Exception as e:  # a loader failure is a finding, not a crash
                self.problems.append(f"{fmt}: trimesh could not load {path}: {e!r}")
                summary = "load failed"
            status = "ok" if len(self.problems) == before else "FAIL"
            print(f"{status} {fmt} {path}: {summary}")


def main(argv):
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    try:
        with open(argv[1]) as f:
            spec = json.load(f)
        # relative paths are relative to the spec's folder
        base = os.path.dirname(os.path.abspath(argv[1]))
        files = {k: os.path.join(base, v) for k, v in spec["files"].items()}
        checker = Checker(spec)
    except (OSError, ValueError, KeyError, TypeError) as e:
        print(f"bad spec {argv[1]}: {e!r}", file=sys.stderr)
        return 2
    if not files:
        print("spec lists no files", file=sys.stderr)
        return 2
    checker.run(files)
    if checker.problems:
        for p in checker.problems:
            print(f"mismatch: {p}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
