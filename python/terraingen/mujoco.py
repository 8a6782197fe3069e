"""MuJoCo adapter: a terrain's solids as geoms of a ``mujoco.MjSpec``, with no XML round trip.

This module owns the mapping from ``Terrain.solids()`` to MuJoCo's model-editing API. It makes
the same model as the crate's MJCF export (``src/export/mjcf.rs``), solid for solid:

- boxes (axis boxes and rotated cuboids) become ``box`` geoms, ``quat`` in MuJoCo's w x y z;
- prisms become one convex ``mesh`` asset each, vertices in terrain coordinates and no
  geom ``pos`` (MuJoCo centres the mesh and composes the offset into the geom frame), with
  ``inertia="shell"``; but by default (``names=False``, as the default file) each ramp and ramp
  corner arrives from ``Terrain.solids(merged=True)`` as a 1 x 1 heightfield and becomes an
  ``hfield`` like the rough patches;
- heightfields (rough patches) become one ``hfield`` asset each (identical ones share one),
  laid out exactly as the MJCF export does (cell diagonals included, a ``flipped`` field transposed and its geom turned 90°
  about z), so the surface is ours, not just at the vertices;
- every geom gets the default class ``<class_prefix>ground`` or ``<class_prefix>overhang``, which
  set ``group`` 0 / 1, ``type`` box (geoms of other types name theirs) and the export's
  colours and nothing else: friction, ``contype``,
  ``conaffinity`` and ``solref`` are MuJoCo's defaults, as in the MJCF file, and are changed in
  one place by editing those classes.

With ``prefix=""`` and ``names=True`` the compiled model equals ``MjModel.from_xml_path`` of the
crate's ``S.xml`` geom for geom (tested in ``python/tests/test_adapters.py``). MuJoCo is imported
only when a function here is called, so ``import terraingen`` never needs it.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np

__all__ = ["add_to_spec", "to_spec", "to_model", "GROUND_RGBA", "OVERHANG_RGBA",
           "FLAT_HFIELD_ELEVATION"]

#: Colour of the ``ground`` class, as in the MJCF export.
GROUND_RGBA = (0.62, 0.6, 0.55, 1.0)
#: Colour of the ``overhang`` class, as in the MJCF export.
OVERHANG_RGBA = (0.85, 0.45, 0.2, 1.0)
#: ``size[2]`` of the hfield of a flat heightfield (all heights equal), as in the MJCF export:
#: MuJoCo needs a positive elevation scale and any value gives the same (flat) surface.
FLAT_HFIELD_ELEVATION = np.float32(1e-3)

_TAGS = ("ground", "overhang")
_GROUPS = {"ground": 0, "overhang": 1}
_RGBA = {"ground": GROUND_RGBA, "overhang": OVERHANG_RGBA}


def _import_mujoco():
    """Imports ``mujoco`` or fails with an ImportError naming the pip package."""
    try:
        import mujoco
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(
            "terraingen.mujoco needs MuJoCo's Python bindings: pip install mujoco") from e
    return mujoco


def _tag_name(tag: Any) -> str:
    """A tag as ``"ground"``/``"overhang"``, from a name or from its index in ``TAGS``."""
    if isinstance(tag, str):
        if tag not in _GROUPS:
            raise ValueError(f"unknown solid tag {tag!r}; expected one of {_TAGS}")
        return tag
    return _TAGS[int(tag)]


def _f32(x: float) -> np.float32:
    """``x`` rounded once to f32, as the MJCF export computes its numbers."""
    return np.float32(x)


def _xd(values) -> list[float]:
    """f32 values as the doubles MuJoCo's XML reader makes of the MJCF export's text.

    The export prints each f32 in its shortest round-trip form and MuJoCo parses that text as a
    double (``0.3`` becomes the double nearest 0.3, not the f32 nearest 0.3). Going through the
    same text makes every ``pos``, ``size`` and ``quat`` of this path bit-identical to the MJCF
    path, not just equal to f32 precision.
    """
    a = np.asarray(values, dtype=np.float32).ravel()
    if a.size <= 8:
        # a solid's few numbers: numpy's per-call cost would dominate (the same shortest text)
        return [float(str(v)) for v in a]
    # terrains repeat a few numbers (tile edges, half sizes): convert each distinct one once
    distinct, inverse = np.unique(a, return_inverse=True)
    return distinct.astype(str).astype(np.float64)[inverse.ravel()].tolist()


#: Faces smaller than this (m²) or thinner than ``MIN_FACE_HEIGHT`` (m) are left out, as the
#: MJCF export does (``MIN_FACE_AREA`` / ``MIN_FACE_HEIGHT`` in ``src/export/mjcf.rs``; MuJoCo
#: refuses faces below 1e-14 m²).
MIN_FACE_AREA = 1e-10
MIN_FACE_HEIGHT = 1e-5


def _prism_mesh(vertices: np.ndarray, faces: np.ndarray):
    """A prism's mesh as the MJCF export writes it (``prism_mesh`` in ``src/export/mjcf.rs``):
    equal vertices welded, too small or too thin faces dropped, vertices renumbered in order
    of first use. A mesh that already is the export's comes back unchanged. (Plain Python: a
    prism has a handful of vertices, for which numpy's per-call cost would dominate.)"""
    welded: list[tuple] = []
    slot: dict[tuple, int] = {}
    remap = []
    for v in map(tuple, vertices.tolist()):
        k = slot.get(v)
        if k is None:
            k = slot[v] = len(welded)
            welded.append(v)
        remap.append(k)
    # the same test in double precision as the export's face_ok (the f32 values, exactly)
    wd = welded
    used: dict[int, int] = {}
    out_faces = []
    for f in faces.tolist():
        t = [remap[i] for i in f]
        a, b, c = (wd[i] for i in t)
        ab = (b[0] - a[0], b[1] - a[1], b[2] - a[2])
        ac = (c[0] - a[0], c[1] - a[1], c[2] - a[2])
        cross = (ab[1] * ac[2] - ab[2] * ac[1], ab[2] * ac[0] - ab[0] * ac[2],
                 ab[0] * ac[1] - ab[1] * ac[0])
        area = 0.5 * math.sqrt(cross[0] ** 2 + cross[1] ** 2 + cross[2] ** 2)
        longest = max(math.dist(a, b), math.dist(b, c), math.dist(c, a))
        if not (area >= MIN_FACE_AREA and 2.0 * area >= MIN_FACE_HEIGHT * longest):
            continue
        out_faces.append([used.setdefault(i, len(used)) for i in t])
    order = sorted(used, key=used.get)
    return (np.array([welded[i] for i in order], dtype=np.float32).reshape(-1, 3),
            np.array(out_faces, dtype=np.int32).reshape(-1, 3))


def _class(spec, name: str, tag: str):
    """The default class ``name`` of ``spec``, created with the export's settings if missing."""
    existing = spec.find_default(name)
    if existing is not None:
        return existing
    cls = spec.add_default(name, spec.default)
    cls.geom.group = _GROUPS[tag]
    cls.geom.type = _import_mujoco().mjtGeom.mjGEOM_BOX
    cls.geom.rgba = list(_RGBA[tag])
    return cls


def _hfield_layout(hf: dict):
    """MuJoCo's hfield for one heightfield solid, exactly as ``src/export/mjcf.rs`` writes it.

    Returns ``(nrow, ncol, size, userdata, centre_xy, z, quat)``; ``userdata`` holds the vertex
    heights above the lowest one (``h - lo`` in float64, rounded to float32, as the file writes
    them), in MjSpec's (compiled) row order, row 0 at the local −y edge.
    """
    heights = np.asarray(hf["heights"], dtype=np.float32)
    if heights.ndim != 2 or heights.shape[0] < 2 or heights.shape[1] < 2:
        raise ValueError(f"heightfield {hf.get('index')}: heights must be a 2-D array of at "
                         f"least 2 x 2 vertices, got shape {heights.shape}")
    mn = np.asarray(hf["min"], dtype=np.float64)
    mx = np.asarray(hf["max"], dtype=np.float64)
    bottom = float(np.float32(hf["bottom"]))
    lo, hi = float(heights.min()), float(heights.max())
    if not bottom < lo:
        raise ValueError(f"heightfield {hf.get('index')}: bottom {bottom} is not below its "
                         f"lowest vertex {lo}")
    # centre and half extents in f64, rounded once to f32 (the export's centre_half)
    cx, cy = (_f32((mn[0] + mx[0]) * 0.5), _f32((mn[1] + mx[1]) * 0.5))
    hx, hy = (_f32((mx[0] - mn[0]) * 0.5), _f32((mx[1] - mn[1]) * 0.5))
    elevation = _f32(hi - lo) if hi > lo else FLAT_HFIELD_ELEVATION
    base = _f32(lo - bottom)
    # heights[j, i]: rows are y (j = 0 at min y), columns x. MjSpec's userdata row 0 is the
    # local -y edge (the XML reader reverses XML's top-first rows; MjSpec does not).
    if hf.get("flipped", False):
        # local x = world y, local y = world -x: local row r is world column i = nx - r
        data = heights.T[::-1, :]
        rx, ry, quat = hy, hx, [1.0, 0.0, 0.0, 1.0]
    else:
        data = heights
        rx, ry, quat = hx, hy, None
    nrow, ncol = data.shape
    size = _xd([rx, ry, elevation, base])
    above = (np.ascontiguousarray(data).ravel().astype(np.float64) - lo).astype(np.float32)
    return nrow, ncol, size, above, (cx, cy), np.float32(lo), quat


def add_to_spec(spec, terrain, prefix: str = "terrain/", pos: Sequence[float] = (0.0, 0.0, 0.0),
                names: bool = False, body=None, class_prefix: str | None = None) -> list:
    """Adds ``terrain``'s solids to ``spec`` as static geoms, in the crate's order: the model of
    the default MJCF export (the ground's axis-aligned boxes of equal height merged into larger
    boxes, unnamed geoms), or with ``names`` the ``--mjcf-names`` export's (one named geom per
    solid).

    Args:
        spec: a ``mujoco.MjSpec`` (a robot model, an mjlab scene, an empty spec, ...).
        terrain: a ``terraingen.Terrain`` (anything with ``solids()`` as the package returns).
        prefix: prepended to the names of the mesh assets (``{prefix}prism_K``), hfield assets
            (``{prefix}hfield_K``) and, with ``names``, geoms (``{prefix}ground_K`` /
            ``{prefix}overhang_K``); ``K`` is the solid's index, as in the MJCF file. Asset
            names must be new in ``spec``: add a second terrain with another prefix.
        pos: offset (x, y, z), metres, added to every geom: the terrain's minimum corner lands
            there.
        names: one geom per solid, named ``{prefix}ground_K`` / ``{prefix}overhang_K`` (as
            ``--mjcf-names`` writes them); off by default: unnamed geoms with the ground boxes
            merged (``terrain.solids(merged=True)``), fewer geoms for MuJoCo to load and step.
        body: the ``MjsBody`` to add the geoms to; default ``spec.worldbody`` (static world
            geoms, which collide with everything but each other). A body without joints is
            static too.
        class_prefix: prefix of the two default classes ``ground`` and ``overhang``; default
            ``prefix``. Existing classes of that name are reused (not changed), so several
            terrains can share them.

    Returns:
        The added ``MjsGeom`` objects in the order of the crate's solid list (one per solid with
        ``names``; a merged box comes where its first solid is).

    Raises:
        ImportError: MuJoCo is not installed (``pip install mujoco``).
        ValueError: an asset name is taken, or a solid cannot be represented (a heightfield
            whose bottom is not below its lowest vertex, a prism without faces).
    """
    mujoco = _import_mujoco()
    if class_prefix is None:
        class_prefix = prefix
    if body is None:
        body = spec.worldbody
    offset = np.asarray(pos, dtype=np.float64).reshape(3)
    offset_xyz = offset.tolist()
    classes = {tag: _class(spec, f"{class_prefix}{tag}", tag) for tag in _TAGS}
    solids = terrain.solids(merged=not names)
    BOX = mujoco.mjtGeom.mjGEOM_BOX

    # one job per solid, run in the crate's solid order so that geom k (and the k-th mesh or
    # hfield asset) comes where the MJCF file has it
    jobs: list[tuple[int, Any]] = []

    boxes = solids.get("boxes")
    if boxes is not None and len(boxes):
        identity = np.array([1.0, 0.0, 0.0, 0.0], dtype=np.float32)
        centres = np.asarray(_xd(boxes["center"])).reshape(-1, 3) + offset
        sizes = np.asarray(_xd(boxes["half_extents"])).reshape(-1, 3)
        quats = np.asarray(_xd(boxes["quat"])).reshape(-1, 4)
        rotated = (~np.all(boxes["quat"] == identity, axis=1)).tolist()
        # plain lists: indexing numpy records box by box would cost more than the geoms
        centres, sizes, quats = centres.tolist(), sizes.tolist(), quats.tolist()
        tags = boxes["tag"].tolist()
        tag_names = {t: _tag_name(t) for t in set(tags)}
        for k, (index, tag) in enumerate(zip(boxes["index"].tolist(), tags)):
            kw = {"type": BOX, "pos": centres[k], "size": sizes[k]}
            if rotated[k]:
                kw["quat"] = quats[k]
            jobs.append((index, (tag_names[tag], None, kw)))

    for prism in solids.get("convex", ()):
        index, tag = int(prism["index"]), _tag_name(prism["tag"])
        verts, faces = _prism_mesh(np.asarray(prism["vertices"], dtype=np.float32),
                                   np.asarray(prism["faces"], dtype=np.int64).reshape(-1, 3))
        if len(faces) < 4:
            raise ValueError(f"solid {index}: a prism needs at least 4 faces, got {len(faces)}")
        name = f"{prefix}prism_{index}"
        if spec.mesh(name) is not None:
            raise ValueError(f"the spec already has a mesh named {name!r}: use another prefix")
        asset = ("mesh", {"name": name, "uservert": verts.astype(np.float64).ravel().tolist(),
                          "userface": faces.ravel().tolist(),
                          "inertia": mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL})
        # vertices are in terrain coordinates: the geom frame is the offset alone
        kw = {"type": mujoco.mjtGeom.mjGEOM_MESH, "meshname": name, "pos": offset.tolist()}
        jobs.append((index, (tag, asset, kw)))

    # identical hfields (grid, size, elevation) share the first one's asset, as in the file
    shared: dict[tuple, str] = {}
    for hf in sorted(solids.get("heightfields", ()), key=lambda h: int(h["index"])):
        index, tag = int(hf["index"]), _tag_name(hf["tag"])
        nrow, ncol, size, data, (cx, cy), z, quat = _hfield_layout(hf)
        key = (nrow, ncol, tuple(size), data.tobytes())
        name, asset = shared.get(key), None
        if name is None:
            name = shared[key] = f"{prefix}hfield_{index}"
            if spec.hfield(name) is not None:
                raise ValueError(f"the spec already has an hfield named {name!r}: use another "
                                 "prefix")
            asset = ("hfield", {"name": name, "nrow": nrow, "ncol": ncol, "size": size,
                                "userdata": data.astype(np.float64).tolist()})
        kw = {"type": mujoco.mjtGeom.mjGEOM_HFIELD, "hfieldname": name,
              "pos": [v + o for v, o in zip(_xd([cx, cy, z]), offset_xyz)]}
        if quat is not None:
            kw["quat"] = quat
        jobs.append((index, (tag, asset, kw)))

    jobs.sort(key=lambda job: job[0])
    added = []
    for index, (tag, asset, kw) in jobs:
        if asset is not None:
            kind, akw = asset
            (spec.add_mesh if kind == "mesh" else spec.add_hfield)(**akw)
        g = body.add_geom(classes[tag], **kw)
        if names:
            g.name = f"{prefix}{tag}_{index}"
        added.append(g)
    return added


def to_spec(terrain, model: str = "terrain", **kwargs):
    """A new ``mujoco.MjSpec`` holding only ``terrain`` (see :func:`add_to_spec`).

    Defaults to ``prefix=""``, the asset names and classes of the MJCF export (``prism_K``,
    ``hfield_K``, classes ``ground`` and ``overhang``) and its merged, unnamed geoms, so that
    it can replace ``MjSpec.from_file("S.xml")`` anywhere, ``attach`` included; ``names=True``
    replaces the ``--mjcf-names`` file. ``kwargs`` go to :func:`add_to_spec`.
    """
    mujoco = _import_mujoco()
    spec = mujoco.MjSpec()
    spec.modelname = model
    kwargs.setdefault("prefix", "")
    add_to_spec(spec, terrain, **kwargs)
    return spec


def to_model(terrain, **kwargs):
    """The compiled ``mujoco.MjModel`` of :func:`to_spec` (``kwargs`` go there)."""
    return to_spec(terrain, **kwargs).compile()
