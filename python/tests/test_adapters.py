"""Tests of the simulator adapters (terraingen.mujoco, terraingen.mjlab, terraingen.isaaclab) and
the PyBullet recipe, each against the real consumer: MuJoCo's compiler and physics, mjlab's own
TerrainGenerator, trimesh (for Isaac Lab, which is not installable here) and PyBullet.

MuJoCo, trimesh and PyBullet are required (they are test dependencies); mjlab is optional and its
test is skipped, with the reason, when it is not installed.
"""

from __future__ import annotations

import importlib
import importlib.util
import math
import os
import subprocess
import sys
import types
from pathlib import Path

import numpy as np
import pytest

import terraingen
from terraingen import _tiles

mujoco = pytest.importorskip("mujoco", reason="the MuJoCo adapter tests need: pip install mujoco")
import terraingen.isaaclab as tg_isaaclab  # noqa: E402
import terraingen.mjlab as tg_mjlab  # noqa: E402
import terraingen.mujoco as tg_mujoco  # noqa: E402

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
RES = 0.05  # heightmap resolution of the checks, metres
RADIUS = 0.05  # dropped spheres, metres
# MuJoCo's soft contacts let a resting body sink into the surface: with the default solref
# (0.02 s, damping ratio 1) a sphere rests about 0.4 mm deep (measured). 2 mm is five times that,
# and a wrong height (a step is 5 cm or more, a rough-ground bump a few cm) is far outside it.
REST_TOL = 2e-3
# ray hits against the exact heightmap samples: both are f32 evaluations of the same surfaces
RAY_TOL = 1e-5


def _generate(**kw):
    kw.setdefault("seed", 3)
    kw.setdefault("grid", (6, 5))
    kw.setdefault("overhangs", True)
    return terraingen.generate(**kw)


@pytest.fixture(scope="module")
def terrain():
    """12 m x 10 m (6 x 5 tiles of 2 m) with boxes, prisms, heightfields and overhangs."""
    t = _generate()
    s = t.solids()
    assert len(s["boxes"]) and len(s["convex"]) and len(s["heightfields"]), \
        "the test terrain must hold every kind of solid"
    assert (s["boxes"]["tag"] == 1).any(), "the test terrain must have overhangs"
    return t


@pytest.fixture(scope="module", params=[False, True], ids=["merged", "mjcf_names"])
def mjcf_export(terrain, tmp_path_factory, request):
    """(path, names): the MJCF export, by default (merged boxes, unnamed geoms) and with
    ``mjcf_names``."""
    path = tmp_path_factory.mktemp("mjcf") / "terrain.xml"
    terrain.save(str(path), mjcf_names=request.param)
    return path, request.param


def _solid_count(t, merged=False) -> int:
    s = t.solids(merged=merged)
    return len(s["boxes"]) + len(s["convex"]) + len(s["heightfields"])


def _flat_open_points(t, model, data, n: int, rng) -> np.ndarray:
    """Up to ``n`` points (x, y, heightmap z) where the ground is flat within 0.1 mm over
    +-0.1 m and nothing (no overhang) is above, at distinct heights where possible."""
    hm = np.asarray(t.heightmap(RES))
    w = 2  # cells each side: +-0.1 m
    cand = []
    for iy in range(w, hm.shape[0] - w, 3):
        for ix in range(w, hm.shape[1] - w, 3):
            win = hm[iy - w:iy + w + 1, ix - w:ix + w + 1]
            if win.max() - win.min() < 1e-4:
                cand.append((iy, ix))
    rng.shuffle(cand)
    points, heights = [], []
    overhangs_only = np.array([0, 1, 0, 0, 0, 0], dtype=np.uint8)
    geomid = np.zeros(1, dtype=np.int32)
    for iy, ix in cand:
        x, y, z = (ix + 0.5) * RES, (iy + 0.5) * RES, float(hm[iy, ix])
        up = mujoco.mj_ray(model, data, np.array([x, y, z + 1e-3]), np.array([0.0, 0, 1]),
                           overhangs_only, 1, -1, geomid)
        if up >= 0:  # an overhang above
            continue
        # prefer new heights, then fill up
        if any(abs(z - h) < 1e-3 for h in heights) and len(points) < n // 2:
            continue
        points.append((x, y, z))
        heights.append(z)
        if len(points) == n:
            break
    return np.array(points)


# ---------------------------------------------------------------- MuJoCo


def test_mujoco_model_has_one_static_geom_per_solid_with_the_export_classes(terrain):
    # by default the ground boxes are merged: fewer geoms
    merged = tg_mujoco.to_model(terrain)
    assert merged.ngeom == _solid_count(terrain, merged=True) < _solid_count(terrain)
    assert all(merged.geom(k).name == "" for k in range(merged.ngeom))
    model = tg_mujoco.to_model(terrain, names=True)
    s = terrain.solids()
    assert model.ngeom == _solid_count(terrain)
    assert model.nbody == 1 and model.nv == 0
    # identical heightfields share an asset: one per distinct (grid, size, heights above the
    # lowest) and no more
    distinct = {(h["heights"].shape, (np.asarray(h["max"]) - np.asarray(h["min"])).tobytes(),
                 np.float32(np.float32(h["heights"]).min() - np.float32(h["bottom"])).tobytes(),
                 bool(h["flipped"]),
                 (h["heights"].astype(np.float64) - h["heights"].min()).astype(np.float32).tobytes())
                for h in s["heightfields"]}
    assert model.nmesh == len(s["convex"]) and model.nhfield == len(distinct)
    assert len(distinct) <= len(s["heightfields"])
    types_ = model.geom_type
    assert (types_ == mujoco.mjtGeom.mjGEOM_BOX).sum() == len(s["boxes"])
    # geoms are in solid order: geom k is solid k, its group its tag
    tags = np.zeros(model.ngeom, dtype=int)
    tags[s["boxes"]["index"]] = s["boxes"]["tag"]
    for c in s["convex"] + s["heightfields"]:
        tags[c["index"]] = terraingen.TAGS.index(c["tag"])
    assert np.array_equal(model.geom_group, tags)
    for k in range(model.ngeom):
        assert model.geom(k).name == f"{terraingen.TAGS[tags[k]]}_{k}"
    assert np.allclose(model.geom_rgba[tags == 0], tg_mujoco.GROUND_RGBA)
    assert np.allclose(model.geom_rgba[tags == 1], tg_mujoco.OVERHANG_RGBA)


def test_mujoco_spec_equals_the_mjcf_export_bit_for_bit(terrain, mjcf_export):
    mjcf_path, names = mjcf_export
    ours = tg_mujoco.to_model(terrain, names=names)
    theirs = mujoco.MjModel.from_xml_path(str(mjcf_path))
    assert ours.ngeom == theirs.ngeom
    assert [ours.geom(k).name for k in range(ours.ngeom)] == \
        [theirs.geom(k).name for k in range(theirs.ngeom)]
    for field in ("geom_type", "geom_pos", "geom_quat", "geom_size", "geom_group", "geom_rgba",
                  "geom_friction", "geom_contype", "geom_conaffinity", "geom_condim",
                  "geom_solref", "geom_solimp", "geom_margin", "geom_aabb", "geom_rbound",
                  "geom_dataid", "mesh_vert", "mesh_face", "mesh_vertnum", "hfield_size",
                  "hfield_nrow", "hfield_ncol", "hfield_data"):
        a, b = getattr(ours, field), getattr(theirs, field)
        assert a.shape == b.shape and np.array_equal(a, b), field


def test_mujoco_rays_hit_the_heightmap(terrain):
    model = tg_mujoco.to_model(terrain)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    hm = np.asarray(terrain.heightmap(RES))
    rng = np.random.default_rng(0)
    cells = rng.integers(0, hm.size, 3000)
    ground_only = np.array([1, 0, 0, 0, 0, 0], dtype=np.uint8)
    top = float(np.asarray(terrain.bounds)[1][2]) + 1.0
    geomid = np.zeros(1, dtype=np.int32)
    errors = []
    for c in cells:
        iy, ix = divmod(int(c), hm.shape[1])
        x, y = (ix + 0.5) * RES, (iy + 0.5) * RES
        # exactly at the cell centre: the default model writes each ramp corner as one
        # heightfield cell, so no vertical face two solids share lies on a ray (as two
        # prisms, MuJoCo's ray entered through that face and reported a point below)
        d = mujoco.mj_ray(model, data, np.array([x, y, top]),
                          np.array([0.0, 0, -1]), ground_only, 1, -1, geomid)
        assert d >= 0, f"the ray at ({x}, {y}) hits nothing"
        errors.append(abs((top - d) - float(hm[iy, ix])))
    assert max(errors) < RAY_TOL, f"largest ray-heightmap difference {max(errors):.3g} m"


@pytest.mark.parametrize("shape", ["sphere", "box"])
def test_mujoco_dropped_bodies_rest_on_the_heightmap(terrain, shape):
    spec = tg_mujoco.to_spec(terrain)
    probe = tg_mujoco.to_model(terrain)
    points = _flat_open_points(terrain, probe, mujoco.MjData(probe), 8,
                               np.random.default_rng(1))
    assert len(points) == 8 and np.ptp(points[:, 2]) > 0.05, \
        "the drops must cover several ground heights"
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.noslip_iterations = 20
    for k, (x, y, z) in enumerate(points):
        body = spec.worldbody.add_body(name=f"drop_{k}", pos=[x, y, z + RADIUS + 0.2])
        body.add_freejoint()
        if shape == "sphere":
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS, 0, 0], condim=6,
                          friction=[1.0, 0.05, 0.05])
        else:
            body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[RADIUS] * 3)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(round(2.0 / model.opt.timestep)))
    for k, (x, y, z) in enumerate(points):
        b = model.body(f"drop_{k}")
        qadr = model.jnt_qposadr[b.jntadr[0]]
        pos = data.qpos[qadr:qadr + 3]
        assert abs(pos[2] - (z + RADIUS)) < REST_TOL, \
            f"{shape} {k} at ({x:.3f}, {y:.3f}) rests at {pos[2] - RADIUS:.4f}, ground {z:.4f}"
        assert math.hypot(pos[0] - x, pos[1] - y) < 0.01, f"{shape} {k} moved sideways"


def test_mujoco_add_to_spec_offsets_prefixes_and_refuses_taken_names(terrain):
    spec = mujoco.MjSpec()
    a = tg_mujoco.add_to_spec(spec, terrain, prefix="a/")
    b = tg_mujoco.add_to_spec(spec, terrain, prefix="b/", pos=(20.0, -3.0, 0.5))
    n = _solid_count(terrain, merged=True)
    assert len(a) == len(b) == n
    c = tg_mujoco.add_to_spec(spec, terrain, prefix="c/", names=True)
    assert len(c) == _solid_count(terrain)
    model = spec.compile()
    assert model.ngeom == 2 * n + len(c)
    assert model.geom(0).name == "" and model.geom(2 * n).name.startswith("c/ground_")
    assert spec.find_default("a/ground") is not None
    assert spec.find_default("b/overhang") is not None
    # the same geoms, moved (mesh geoms included: their frame is the offset)
    assert np.allclose(model.geom_pos[n:2 * n], model.geom_pos[:n] + [20.0, -3.0, 0.5],
                       atol=1e-12)
    assert np.array_equal(model.geom_size[n:2 * n], model.geom_size[:n])
    with pytest.raises(ValueError, match="use another prefix"):
        tg_mujoco.add_to_spec(spec, terrain, prefix="a/")


def test_mujoco_flipped_and_plain_heightfields_follow_our_cell_diagonals():
    """Hand-made heightfields (generated terrains rarely hold a flipped one): MuJoCo's surface at
    points inside cells is our triangulation, (i, j)-(i+1, j+1) diagonals unless flipped."""
    rng = np.random.default_rng(7)
    nx, ny = 4, 3
    fields = []
    for k, flipped in enumerate((False, True)):
        heights = rng.uniform(0.0, 0.3, (ny + 1, nx + 1)).astype(np.float32)
        x0 = 5.0 * k
        fields.append({"index": k, "tag": "ground", "min": np.float32([x0, 0.0]),
                       "max": np.float32([x0 + nx * 0.5, ny * 0.5]), "bottom": -0.5,
                       "heights": heights, "flipped": flipped})

    class Handmade:
        def solids(self, merged=False):
            return {"boxes": np.zeros(0, dtype=[("index", "<i4"), ("tag", "u1"),
                                                ("center", "<f4", (3,)),
                                                ("half_extents", "<f4", (3,)),
                                                ("quat", "<f4", (4,))]),
                    "convex": [], "heightfields": fields}

    model = tg_mujoco.to_model(Handmade())
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    geomid = np.zeros(1, dtype=np.int32)
    for f in fields:
        h = f["heights"].astype(np.float64)
        for _ in range(200):
            u, v = rng.uniform(0, nx), rng.uniform(0, ny)
            i, j = min(int(u), nx - 1), min(int(v), ny - 1)
            s, t = u - i, v - j
            if not f["flipped"]:  # split along (i, j)-(i+1, j+1)
                if s >= t:
                    want = (h[j, i] + s * (h[j, i + 1] - h[j, i])
                            + t * (h[j + 1, i + 1] - h[j, i + 1]))
                else:
                    want = (h[j, i] + t * (h[j + 1, i] - h[j, i])
                            + s * (h[j + 1, i + 1] - h[j + 1, i]))
            else:  # split along (i+1, j)-(i, j+1)
                if s + t <= 1:
                    want = h[j, i] + s * (h[j, i + 1] - h[j, i]) + t * (h[j + 1, i] - h[j, i])
                else:
                    want = (h[j + 1, i + 1] + (1 - s) * (h[j + 1, i] - h[j + 1, i + 1])
                            + (1 - t) * (h[j, i + 1] - h[j + 1, i + 1]))
            x, y = float(f["min"][0]) + u * 0.5, v * 0.5
            d = mujoco.mj_ray(model, data, np.array([x, y, 2.0]), np.array([0.0, 0, -1]),
                              None, 1, -1, geomid)
            assert abs((2.0 - d) - want) < 1e-5, (f["flipped"], u, v, 2.0 - d, want)


# ---------------------------------------------------------------- lazy imports


def _run(code: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)


def test_importing_terraingen_and_the_adapters_imports_no_simulator():
    r = _run("import sys, terraingen, terraingen.mujoco, terraingen.mjlab, terraingen.isaaclab\n"
             "bad = [m for m in ('mujoco', 'mjlab', 'isaaclab', 'trimesh', 'pybullet') "
             "if m in sys.modules]\n"
             "assert not bad, bad\n")
    assert r.returncode == 0, r.stderr


@pytest.mark.parametrize("module,call,package", [
    ("mujoco", "terraingen.mujoco.to_spec(None)", "pip install mujoco"),
    ("trimesh", "terraingen.isaaclab.terraingen_terrain(0.0, None)", "pip install trimesh"),
    ("mjlab", "terraingen.mjlab.TerrainGenSubTerrainCfg", "pip install mjlab"),
])
def test_a_missing_simulator_package_is_named(module, call, package):
    r = _run(f"import sys; sys.modules[{module!r}] = None\n"
             "import terraingen, terraingen.mujoco, terraingen.mjlab, terraingen.isaaclab\n"
             f"try:\n    {call}\nexcept ImportError as e:\n    print(e)\n    sys.exit(3)\n")
    assert r.returncode == 3, r.stderr
    assert package in r.stdout


# ---------------------------------------------------------------- shared tile conventions


def test_difficulty_maps_to_the_nearest_level_and_sizes_to_whole_tiles():
    assert [_tiles.level_for(d, 10) for d in (0.0, 0.05, 0.5, 0.95, 1.0, 1.7, -1)] == \
        [0, 0, 5, 9, 9, 9, 0]
    assert _tiles.level_for(0.3, 1) == 0
    assert _tiles.grid_for((8.0, 6.0), 2.0) == (4, 3)
    with pytest.raises(ValueError, match="whole number"):
        _tiles.grid_for((8.0, 5.0), 2.0)
    assert _tiles.seed_for(1, 0.5) == _tiles.seed_for(1, 0.5) != _tiles.seed_for(1, 0.25)


# ---------------------------------------------------------------- mjlab


def _mjlab_terrain_generator():
    """mjlab's terrain generator module. mjlab's package ``__init__`` imports its whole RL stack
    (warp, mujoco_warp, torch.jit); when that fails here (torch 2.16 has no ``torch.jit.script``)
    the generator's own modules, which need only mujoco, numpy and scipy, are loaded unchanged
    from the installed package without running the package ``__init__`` files."""
    try:
        from mjlab.terrains import terrain_generator
        return terrain_generator
    except ImportError:
        pass
    except Exception:
        pass
    spec = importlib.util.find_spec("mjlab")
    if spec is None:
        pytest.skip("mjlab is not installed (pip install mjlab)")
    pytest.importorskip("scipy", reason="mjlab's terrain utilities need scipy")
    root = spec.submodule_search_locations[0]
    for name in [m for m in sys.modules if m == "mjlab" or m.startswith("mjlab.")]:
        del sys.modules[name]
    for name, sub in (("mjlab", ""), ("mjlab.terrains", "terrains"), ("mjlab.utils", "utils")):
        stub = types.ModuleType(name)
        stub.__path__ = [os.path.join(root, sub)]
        sys.modules[name] = stub
    return importlib.import_module("mjlab.terrains.terrain_generator")


def test_mjlab_generator_places_our_tiles(monkeypatch):
    tg = _mjlab_terrain_generator()
    made = []
    real = _tiles.tile_terrain

    def recording(size, **kw):
        t = real(size, **kw)
        made.append((kw, t))
        return t

    monkeypatch.setattr(_tiles, "tile_terrain", recording)
    Cfg = tg_mjlab.TerrainGenSubTerrainCfg
    assert issubclass(Cfg, tg.SubTerrainCfg)
    patches = {"spawn": tg.FlatPatchSamplingCfg(num_patches=3)}
    gcfg = tg.TerrainGeneratorCfg(seed=11, size=(8.0, 6.0), num_rows=3, num_cols=1,
                                  curriculum=True, sub_terrains={"tg": Cfg(
                                      flat_patch_sampling=patches, levels=3)})
    gen = tg.TerrainGenerator(gcfg)
    spec = mujoco.MjSpec()
    gen.compile(spec)
    model = spec.compile()
    assert len(made) == 3
    # rows 0, 1, 2 of a 3-row curriculum: difficulties 0, 0.5, 1 -> our levels 0, 1, 2
    assert [kw["difficulty"] for kw, _ in made] == [0.0, 0.5, 1.0]
    # graded by our levels: level 0 keeps risers to 5 cm and overhangs at the top of their
    # clearance range; the top level is the config itself
    easy, top = made[0][1].metadata["config"], made[2][1].metadata["config"]
    assert easy["max_riser"] == 0.05 and easy["overhangs"]["clearance"][0] == 1.0
    assert top["max_riser"] is None and top["overhangs"]["clearance"][0] < 1.0
    assert len({kw["seed"] for kw, _ in made}) == 3
    assert model.ngeom == sum(_solid_count(t, merged=True) for _, t in made)
    start = 0
    for row, (kw, t) in enumerate(made):
        corner = gen._get_sub_terrain_position(row, 0)
        alone = tg_mujoco.to_model(t)
        n = alone.ngeom
        # each tile's geoms are ours, moved to the tile corner (mesh geoms included)
        assert np.allclose(model.geom_pos[start:start + n], alone.geom_pos + corner, atol=1e-9)
        assert np.array_equal(model.geom_size[start:start + n], alone.geom_size)
        assert np.allclose(gen.terrain_origins[row, 0], np.asarray(t.spawns)[0] + corner)
        got = gen.flat_patches["spawn"][row, 0]
        assert np.allclose(got[0], np.asarray(t.spawns)[0] + corner)
        start += n
    # the same generator seed gives the same grid
    again = tg.TerrainGenerator(tg.TerrainGeneratorCfg(
        seed=11, size=(8.0, 6.0), num_rows=3, num_cols=1, curriculum=True,
        sub_terrains={"tg": Cfg(flat_patch_sampling=patches, levels=3)}))
    spec2 = mujoco.MjSpec()
    again.compile(spec2)
    assert np.array_equal(spec2.compile().geom_pos, model.geom_pos)

    # a sphere dropped on a tile's spawn origin rests there
    origin = gen.terrain_origins[2, 0]
    body = spec.worldbody.add_body(pos=[origin[0], origin[1], origin[2] + RADIUS + 0.2])
    body.add_freejoint()
    body.add_geom(type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[RADIUS, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_step(model, data, nstep=int(round(2.0 / model.opt.timestep)))
    assert abs(data.qpos[2] - (origin[2] + RADIUS)) < REST_TOL


# ---------------------------------------------------------------- Isaac Lab (trimesh only)


def _top_at(mesh, x: float, y: float) -> float:
    """Highest point of ``mesh`` on the vertical line through (x, y): barycentric heights of
    the triangles whose xy projection holds the point (no ray library needed)."""
    tri = np.asarray(mesh.triangles, dtype=np.float64)
    a, b, c = tri[:, 0], tri[:, 1], tri[:, 2]
    v0, v1 = b[:, :2] - a[:, :2], c[:, :2] - a[:, :2]
    p = np.array([x, y]) - a[:, :2]
    den = v0[:, 0] * v1[:, 1] - v1[:, 0] * v0[:, 1]
    ok = np.abs(den) > 1e-12
    s = np.where(ok, (p[:, 0] * v1[:, 1] - v1[:, 0] * p[:, 1]) / np.where(ok, den, 1), -1)
    t = np.where(ok, (v0[:, 0] * p[:, 1] - p[:, 0] * v0[:, 1]) / np.where(ok, den, 1), -1)
    inside = ok & (s >= -1e-9) & (t >= -1e-9) & (s + t <= 1 + 1e-9)
    z = a[:, 2] + s * (b[:, 2] - a[:, 2]) + t * (c[:, 2] - a[:, 2])
    assert inside.any(), f"no triangle above or below ({x}, {y})"
    return float(z[inside].max())


def test_isaaclab_sub_terrain_meshes_origin_and_bounds():
    trimesh = pytest.importorskip("trimesh", reason="pip install trimesh")
    Cfg = tg_isaaclab.TerrainGenTerrainCfg
    cfg = Cfg(size=(8.0, 6.0), seed=5, levels=5)
    assert cfg.function is tg_isaaclab.terraingen_terrain
    meshes, origin = cfg.function(0.8, cfg)
    t = _tiles.tile_terrain(cfg.size, difficulty=0.8, seed=_tiles.seed_for(5, 0.8),
                            tile_size=cfg.tile_size, overhangs=True, levels=5)
    assert all(isinstance(m, trimesh.Trimesh) for m in meshes)
    # every solid a closed mesh of its own
    bodies = [b for m in meshes for b in m.split(only_watertight=False)]
    assert len(bodies) == _solid_count(t)
    assert all(b.is_watertight for b in bodies)
    ground = meshes[0]
    assert np.allclose(ground.bounds[:, :2], [[0.0, 0.0], [8.0, 6.0]], atol=1e-6)
    # the origin is on the ground, inside the tile
    assert 0 <= origin[0] <= 8 and 0 <= origin[1] <= 6
    assert abs(_top_at(ground, origin[0], origin[1]) - origin[2]) < 1e-5
    # deterministic for the same (seed, difficulty), as Isaac Lab's tile cache assumes
    again, origin2 = cfg.function(0.8, cfg)
    assert np.array_equal(again[0].vertices, ground.vertices) and np.array_equal(origin2, origin)
    other, _ = cfg.function(0.3, cfg)
    assert not (len(other[0].vertices) == len(ground.vertices)
                and np.array_equal(other[0].vertices, ground.vertices))


# ---------------------------------------------------------------- PyBullet recipe


def test_pybullet_recipe_drops_rest_on_heightmap(terrain):
    p = pytest.importorskip("pybullet", reason="pip install pybullet")
    spec = importlib.util.spec_from_file_location("pybullet_recipe",
                                                  EXAMPLES / "pybullet_recipe.py")
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    probe = tg_mujoco.to_model(terrain)
    points = _flat_open_points(terrain, probe, mujoco.MjData(probe), 8,
                               np.random.default_rng(2))
    assert np.ptp(points[:, 2]) > 0.05
    client = p.connect(p.DIRECT)
    try:
        bodies = recipe.load_terrain(p, terrain, client)
        assert len(bodies) == 1 + int((terrain.solids()["boxes"]["tag"] == 1).sum())
        rest = recipe.drop_spheres(p, points, radius=RADIUS, client=client)
    finally:
        p.disconnect(client)
    # Bullet rests a sphere within its contact slop (measured 1e-5 m) of the surface
    assert np.all(np.abs(rest[:, 2] - RADIUS - points[:, 2]) < REST_TOL), rest[:, 2] - points[:, 2]
    assert np.all(np.hypot(rest[:, 0] - points[:, 0], rest[:, 1] - points[:, 1]) < 0.01)


def _isaaclab_source_root():
    """The folder holding Isaac Lab's ``utils/configclass.py`` and ``terrains/``: the installed
    package itself, or, in the PyPI wheel, ``isaaclab/source/isaaclab/isaaclab``."""
    spec = importlib.util.find_spec("isaaclab")
    if spec is None or not spec.submodule_search_locations:
        return None
    base = Path(spec.submodule_search_locations[0])
    for root in (base, base / "source" / "isaaclab" / "isaaclab"):
        if (root / "utils" / "configclass.py").exists() and \
                (root / "terrains" / "sub_terrain_cfg.py").exists():
            return root
    return None


def test_isaaclab_configclass_takes_our_config_as_its_generator_does(monkeypatch):
    """With Isaac Lab's own ``configclass`` and ``SubTerrainBaseCfg`` (loaded unchanged from the
    installed package without Isaac Sim, which its package ``__init__`` needs), our config is a
    real subclass, and the generator's steps work on it: copy, set ``difficulty`` and ``seed``,
    ``to_dict`` and its md5 hash (the tile cache key), then ``function(difficulty, cfg)``."""
    root = _isaaclab_source_root()
    if root is None:
        pytest.skip("Isaac Lab's sources are not installed (pip install --no-deps isaaclab)")
    pytest.importorskip("torch", reason="isaaclab.utils.dict imports torch")
    for name in [m for m in sys.modules if m == "isaaclab" or m.startswith("isaaclab.")]:
        monkeypatch.delitem(sys.modules, name)
    for name, sub in (("isaaclab", root), ("isaaclab.utils", root / "utils"),
                      ("isaaclab.terrains", root / "terrains")):
        stub = types.ModuleType(name)
        stub.__path__ = [str(sub)]
        monkeypatch.setitem(sys.modules, name, stub)
    configclass = importlib.import_module("isaaclab.utils.configclass").configclass
    dict_utils = importlib.import_module("isaaclab.utils.dict")
    sys.modules["isaaclab.utils"].configclass = configclass
    base = importlib.import_module("isaaclab.terrains.sub_terrain_cfg").SubTerrainBaseCfg
    sys.modules["isaaclab.terrains"].SubTerrainBaseCfg = base
    monkeypatch.setattr(tg_isaaclab, "_CLASS", None)
    Cfg = tg_isaaclab.TerrainGenTerrainCfg
    assert issubclass(Cfg, base) and tg_isaaclab.ISAACLAB_AVAILABLE
    cfg = Cfg(size=(8.0, 6.0), seed=5, proportion=0.5)
    tile = cfg.copy()
    tile.difficulty = 0.4
    tile.seed = 11
    as_dict = tile.to_dict()
    assert as_dict["function"] == "terraingen.isaaclab:terraingen_terrain"
    assert dict_utils.dict_to_md5_hash(as_dict) != dict_utils.dict_to_md5_hash(cfg.to_dict())
    meshes, origin = tile.function(0.4, tile)
    assert np.allclose(meshes[0].bounds[:, :2], [[0.0, 0.0], [8.0, 6.0]], atol=1e-6)
    assert origin.shape == (3,)
