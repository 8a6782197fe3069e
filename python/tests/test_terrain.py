"""Tests of the terraingen Python bindings: the terrains, arrays and files they give are the
crate's (byte-equal to what the command-line tool writes for the same inputs), errors map to
the right exception classes with the crate's messages, and long work releases the GIL."""

import json
import pickle
import os
import pathlib
import re
import subprocess
import sys
import threading
import time
from xml.etree import ElementTree

import numpy as np
import pytest

import terraingen

# ---------------------------------------------------------------------------------------------
# import and basic attributes


def test_import_pulls_in_no_simulator_or_mesh_library():
    code = (
        "import sys, terraingen; "
        "print([m for m in ('gymnasium', 'mujoco', 'trimesh', 'torch') if m in sys.modules])"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


def test_generate_gives_the_requested_grid(small):
    assert small.seed == 3
    assert small.grid == (6, 6)
    assert small.tile_size == 2.0
    b = small.bounds
    assert b.dtype == np.float32 and b.shape == (2, 3)
    assert b[0, 0] == 0.0 and b[0, 1] == 0.0
    assert b[1, 0] == 12.0 and b[1, 1] == 12.0
    assert b[0, 2] < 0.0 < b[1, 2]
    assert len(small.tile_names) == 36
    assert small.overhang_count > 0
    assert "seed=3" in repr(small) and "grid=6x6" in repr(small)


def test_defaults_are_the_clis():
    t = terraingen.generate(seed=1, grid=(3, 3))
    cfg = t.config
    assert cfg["grid"] == [3, 3] and cfg["tile_size"] == 2.0
    assert cfg["overhangs"] is not None
    flat = terraingen.generate(seed=1, grid=(3, 3), overhangs=False)
    assert flat.config["overhangs"] is None and flat.overhang_count == 0


def test_tags_and_version():
    assert terraingen.TAGS == ("ground", "overhang")
    assert re.fullmatch(r"\d+\.\d+\.\d+.*", terraingen.__version__)


# ---------------------------------------------------------------------------------------------
# meshes


def obj_counts(text):
    """(vertices, faces) of each object of an OBJ file."""
    counts, name = {}, None
    for line in text.splitlines():
        if line.startswith("o "):
            name = line[2:].strip()
            counts[name] = [0, 0]
        elif line.startswith("v "):
            counts[name][0] += 1
        elif line.startswith("f "):
            counts[name][1] += 1
    return counts


@pytest.mark.parametrize("part", ["all", "ground", "overhangs"])
def test_mesh_is_finite_with_indices_in_range_and_no_degenerate_triangle(small, part):
    v, f = small.mesh(part)
    assert v.dtype == np.float32 and v.ndim == 2 and v.shape[1] == 3
    assert f.dtype == np.int32 and f.ndim == 2 and f.shape[1] == 3
    assert len(v) > 0 and len(f) > 0
    assert np.isfinite(v).all()
    assert f.min() >= 0 and f.max() < len(v)
    a, b, c = (v[f[:, k]].astype(np.float64) for k in range(3))
    area = 0.5 * np.linalg.norm(np.cross(b - a, c - a), axis=1)
    assert (area > 0).all()


def test_mesh_parts_add_up_and_match_the_clis_obj(small, cli, tmp_path):
    cli("--seed", 3, "--grid", "6x6", "--out", "t.obj", cwd=tmp_path)
    counts = obj_counts((tmp_path / "t.obj").read_text())
    gv, gf = small.mesh("ground")
    ov, of = small.mesh("overhangs")
    av, af = small.mesh("all")
    assert counts["ground"] == [len(gv), len(gf)]
    assert counts["overhangs"] == [len(ov), len(of)]
    assert len(av) == len(gv) + len(ov) and len(af) == len(gf) + len(of)
    np.testing.assert_array_equal(av[: len(gv)], gv)
    np.testing.assert_array_equal(af[len(gf) :], of + len(gv))


def test_mesh_refuses_an_unknown_part(small):
    with pytest.raises(ValueError, match="part must be"):
        small.mesh("roof")


def test_to_trimesh_keeps_the_arrays(small):
    trimesh = pytest.importorskip("trimesh")
    m = small.to_trimesh("ground")
    v, f = small.mesh("ground")
    assert isinstance(m, trimesh.Trimesh)
    np.testing.assert_array_equal(np.asarray(m.vertices, dtype=np.float32), v)
    np.testing.assert_array_equal(np.asarray(m.faces), f)
    # the ground is closed solids with outward faces: positive volume
    assert m.volume > 0


# ---------------------------------------------------------------------------------------------
# files: byte-equal to the CLI's


def files_of(folder):
    return {p.name: p.read_bytes() for p in sorted(pathlib.Path(folder).iterdir()) if p.is_file()}


def test_save_all_formats_equals_the_cli(small, cli, tmp_path):
    cli("--seed", 3, "--grid", "6x6", "--formats", "all", "--out", "cli/", cwd=tmp_path)
    written = small.save(tmp_path / "py", formats="all")
    want = files_of(tmp_path / "cli")
    got = files_of(tmp_path / "py")
    assert sorted(got) == sorted(want)
    for name in want:
        assert got[name] == want[name], name
    assert [pathlib.Path(p).name for p in written][-1] == "terrain.json"
    assert sorted(pathlib.Path(p).name for p in written) == sorted(want)


@pytest.mark.parametrize(
    "formats,y_up", [(["mjcf", "meta"], True), (["obj"], True), (["heightmap", "meta"], False),
                     ("urdf,voxels,clearance", False), ("stl,ply,glb,usda,preview", True)]
)
def test_save_formats_equal_the_cli_with_options(cli, tmp_path, formats, y_up):
    listed = formats if isinstance(formats, str) else ",".join(formats)
    cli(
        "--seed", 11, "--grid", "5x4", "--tile-size", "1.5", "--formats", listed,
        "--resolution", "0.1", "--voxel-size", "0.2", *(["--y-up"] if y_up else []),
        "--name", "x", "--out", "cli/", cwd=tmp_path,
    )
    t = terraingen.generate(seed=11, grid=(5, 4), tile_size=1.5)
    t.save(tmp_path / "py", formats=formats, name="x", resolution=0.1, voxel_size=0.2, y_up=y_up)
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")


@pytest.mark.parametrize("file", ["t.xml", "t.obj", "t.json", "t_heightmap.npy", "t.urdf"])
def test_save_one_file_by_extension_equals_the_cli(small, cli, tmp_path, file):
    cli("--seed", 3, "--grid", "6x6", "--out", f"cli/{file}", cwd=tmp_path)
    written = small.save(tmp_path / "py" / file)
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    assert pathlib.Path(written[-1]).name == file


def test_save_into_a_folder_defaults_to_obj_and_meta(small, tmp_path):
    written = small.save(str(tmp_path) + "/out/")
    assert [pathlib.Path(p).name for p in written] == ["terrain.obj", "terrain.json"]


def test_config_file_and_overrides_equal_the_cli(cli, tmp_path):
    (tmp_path / "c.ron").write_text(
        "(grid: (9, 9), tile_size: 1.0, border: Some(0.0), overhangs: Some((density: 0.2)))\n"
    )
    cli("--seed", 5, "--config", "c.ron", "--grid", "7x5", "--formats", "obj,mjcf,meta",
        "--out", "cli/", cwd=tmp_path)
    t = terraingen.generate(seed=5, config=tmp_path / "c.ron", grid=(7, 5))
    assert t.grid == (7, 5) and t.tile_size == 1.0
    t.save(tmp_path / "py", formats=["obj", "mjcf", "meta"])
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    # the config file's grid holds when grid is not given
    assert terraingen.generate(seed=5, config=str(tmp_path / "c.ron")).grid == (9, 9)


def test_no_overhangs_equals_the_cli(cli, tmp_path):
    cli("--seed", 2, "--grid", "4x4", "--no-overhangs", "--out", "cli/t.xml", cwd=tmp_path)
    terraingen.generate(seed=2, grid=(4, 4), overhangs=False).save(tmp_path / "py" / "t.xml")
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")


def test_calls_that_change_the_rules_between_them_each_equal_the_cli(cli, tmp_path):
    """`generate` reuses the previous call's edge rules for the built-in library when the
    connectivity settings, tile size and ground bottom agree: calls alternating between tile
    sizes and connectivity settings each give the CLI's files."""
    cases = [
        ("a", 4, ["--tile-size", "2.0"], {"tile_size": 2.0}),
        ("b", 4, ["--tile-size", "1.5"], {"tile_size": 1.5}),
        ("c", 4, ["--config", "q.ron"], {"config": tmp_path / "q.ron"}),
        ("d", 4, ["--tile-size", "2.0"], {"tile_size": 2.0}),
        ("e", 7, ["--tile-size", "2.0"], {"tile_size": 2.0}),
    ]
    (tmp_path / "q.ron").write_text("(connectivity: (quantum: 0.02))\n")
    for name, seed, flags, kwargs in cases:
        cli("--seed", seed, "--grid", "5x4", *flags, "--formats", "obj,meta",
            "--out", f"cli-{name}/", cwd=tmp_path)
        terraingen.generate(seed=seed, grid=(5, 4), **kwargs).save(
            tmp_path / f"py-{name}", formats=["obj", "meta"])
        assert files_of(tmp_path / f"py-{name}") == files_of(tmp_path / f"cli-{name}"), name
    assert files_of(tmp_path / "py-a") == files_of(tmp_path / "py-d")
    assert files_of(tmp_path / "py-a") != files_of(tmp_path / "py-b")


def test_config_dict_round_trips_through_the_metadata(small):
    cfg = small.metadata["config"]
    assert cfg == small.config
    again = terraingen.generate(seed=3, config=cfg)
    assert again == small
    # a partial dict keeps the other defaults, like a partial RON file
    t = terraingen.generate(seed=3, config={"grid": [6, 6]})
    assert t == small


# ---------------------------------------------------------------------------------------------
# rasters, sites, metadata, solids


def test_heightmap_clearance_and_voxels_equal_the_npy_files(small, tmp_path):
    small.save(tmp_path, formats="heightmap,clearance,voxels,meta", resolution=0.1, voxel_size=0.2)
    h = np.load(tmp_path / "terrain_heightmap.npy")
    c = np.load(tmp_path / "terrain_clearance.npy")
    vox = np.load(tmp_path / "terrain_voxels.npy")
    hm = small.heightmap(0.1)
    assert hm.dtype == np.float32 and hm.shape == (120, 120)
    np.testing.assert_array_equal(hm, h)
    np.testing.assert_array_equal(small.clearance(0.1), c)
    np.testing.assert_array_equal(small.voxels(0.2), vox)
    assert vox.dtype == np.uint8 and vox.shape[:2] == (60, 60)
    meta = json.loads((tmp_path / "terrain.json").read_text())
    np.testing.assert_allclose(small.voxel_origin(0.2), meta["voxels"]["origin"])
    # overhangs leave finite clearance somewhere, open ground is inf
    assert np.isinf(c).any() and np.isfinite(c).any()


def test_heightmap_layout_is_rows_of_y(small):
    """Row iy samples y = (iy + 0.5) * res: it must match the ground mesh's top there."""
    res = 0.5
    hm = small.heightmap(res)
    assert hm.shape == (24, 24)
    flat = terraingen.generate(seed=3, grid=(6, 6), overhangs=False)
    np.testing.assert_array_equal(flat.heightmap(res), hm)
    # the spawn tile (middle of the west column) is flat_h0: top z = 0
    iy = int((small.grid[1] // 2 + 0.5) * small.tile_size / res)
    assert hm[iy, 0] == 0.0


def test_spawns_goals_and_metadata_agree(small, tmp_path):
    meta = small.metadata
    s, g = small.spawns, small.goals
    assert s.dtype == np.float32 and s.shape[1] == 3 and len(s) > 0 and len(g) > 0
    np.testing.assert_array_equal(s, np.array(meta["spawns"], dtype=np.float32))
    np.testing.assert_array_equal(g, np.array(meta["goals"], dtype=np.float32))
    assert meta["seed"] == 3 and meta["grid"]["width"] == 6
    # .metadata is exactly the meta file's content
    small.save(tmp_path, formats="meta")
    assert json.loads((tmp_path / "terrain.json").read_text()) == meta


def test_solids_follow_the_contract(small, tmp_path):
    solids = small.solids()
    boxes, convex, fields = solids["boxes"], solids["convex"], solids["heightfields"]
    assert boxes.dtype == np.dtype(
        [("index", "<i4"), ("tag", "u1"), ("center", "<f4", (3,)),
         ("half_extents", "<f4", (3,)), ("quat", "<f4", (4,))]
    )
    indices = sorted([int(i) for i in boxes["index"]] + [c["index"] for c in convex]
                     + [h["index"] for h in fields])
    # every solid exactly once
    assert indices == list(range(small.solid_count))
    assert (boxes["half_extents"] > 0).all()
    np.testing.assert_allclose(np.linalg.norm(boxes["quat"], axis=1), 1.0, rtol=1e-6)
    # the overhangs are rotated boxes, as many as the metadata's records point at
    meta = small.metadata
    overhang_solids = {o["solid"] for o in meta["overhangs"]}
    assert set(boxes["index"][boxes["tag"] == 1].tolist()) == overhang_solids
    for c in convex:
        v, f = c["vertices"], c["faces"]
        assert c["tag"] in terraingen.TAGS
        assert v.dtype == np.float32 and f.dtype == np.int32 and f.max() < len(v)
    for h in fields:
        assert h["heights"].dtype == np.float32 and h["heights"].ndim == 2
        assert (h["heights"] > h["bottom"]).all()
        assert (h["max"] > h["min"]).all()
    # with mjcf_names, one MJCF geom per solid, in index order, with exactly our numbers;
    # by default the file merges ground boxes, as solids(merged=True) does
    small.save(tmp_path / "n.xml", mjcf_names=True)
    check_solids_against_mjcf(small, tmp_path / "n.xml", merged=False)
    small.save(tmp_path / "t.xml")
    check_solids_against_mjcf(small, tmp_path / "t.xml", merged=True)
    assert len(small.solids(merged=True)["boxes"]) < len(boxes)


def floats(text):
    return np.array([float(x) for x in text.split()], dtype=np.float32)


def check_solids_against_mjcf(terrain, path, merged):
    """Every entry of `terrain.solids(merged)` is the MJCF file's geom at its place (entries
    in index order; all solids when not merged), bit for bit: boxes' pos/size/quat, prisms'
    mesh assets, heightfields' elevation."""
    solids = terrain.solids(merged=merged)
    root = ElementTree.parse(path).getroot()
    written = root.find("worldbody").findall(".//geom")
    order = sorted([int(b["index"]) for b in solids["boxes"]]
                   + [c["index"] for c in solids["convex"]]
                   + [h["index"] for h in solids["heightfields"]])
    assert len(written) == len(order)
    if not merged:
        assert order == list(range(terrain.solid_count))
    geoms = dict(zip(order, written))
    meshes = {m.get("name"): m for m in root.find("asset").findall("mesh")}
    hfields = {h.get("name"): h for h in root.find("asset").findall("hfield")}
    tag_of = {}
    for b in solids["boxes"]:
        k = int(b["index"])
        tag_of[k] = terraingen.TAGS[b["tag"]]
        g = geoms[k]
        assert g.get("type", "box") == "box"  # the classes' default type
        np.testing.assert_array_equal(floats(g.get("pos")), b["center"])
        np.testing.assert_array_equal(floats(g.get("size")), b["half_extents"])
        quat = floats(g.get("quat")) if g.get("quat") else np.float32([1, 0, 0, 0])
        np.testing.assert_array_equal(quat, b["quat"])
    for c in solids["convex"]:
        k = c["index"]
        tag_of[k] = c["tag"]
        assert geoms[k].get("type") == "mesh" and geoms[k].get("mesh") == f"prism_{k}"
        m = meshes[f"prism_{k}"]
        np.testing.assert_array_equal(floats(m.get("vertex")).reshape(-1, 3), c["vertices"])
        np.testing.assert_array_equal(
            np.array(m.get("face").split(), dtype=np.int32).reshape(-1, 3), c["faces"])
    for h in solids["heightfields"]:
        k = h["index"]
        tag_of[k] = h["tag"]
        assert geoms[k].get("type") == "hfield"
        f = hfields[geoms[k].get("hfield")]
        ny1, nx1 = h["heights"].shape
        assert (int(f.get("nrow")), int(f.get("ncol"))) == (ny1, nx1)
        # the MJCF's first elevation row is the +y edge (MuJoCo's order): ours is min y; the
        # heights are written above the lowest one (an identical field shares the asset)
        elevation = floats(f.get("elevation")).reshape(ny1, nx1)
        above = (h["heights"].astype(np.float64) - h["heights"].min()).astype(np.float32)
        np.testing.assert_array_equal(elevation, np.flipud(above))
    assert sorted(tag_of) == order
    for k, g in geoms.items():
        assert g.get("class") == tag_of[k]


def rough_terrain():
    """A small ground-only terrain with both prisms (ramps) and heightfields (rough tiles)."""
    for seed in range(60):
        t = terraingen.generate(seed=seed, grid=(5, 5), overhangs=False)
        s = t.solids()
        if s["convex"] and s["heightfields"]:
            return t
    pytest.fail("no terrain with ramps and rough tiles in 60 seeds")


def test_prisms_and_heightfields_are_the_mjcf_files(tmp_path):
    t = rough_terrain()
    t.save(tmp_path / "t.xml", mjcf_names=True)
    check_solids_against_mjcf(t, tmp_path / "t.xml", merged=False)
    for c in t.solids()["convex"]:
        v, f = c["vertices"].astype(np.float64), c["faces"]
        # closed and outward: positive volume by the divergence theorem
        volume = np.einsum("ij,ij->i", v[f[:, 0]], np.cross(v[f[:, 1]], v[f[:, 2]])).sum() / 6
        assert volume > 0


def test_solids_heightfield_rows_are_y():
    """A rough-ground block's heights[j, i] is the top at grid vertex (i, j) (x from column i,
    y from row j): every such point is a vertex of the crate's ground mesh, and the transposed
    reading is not."""
    t = rough_terrain()
    fields = t.solids()["heightfields"]
    v, _ = t.mesh("ground")

    def on_mesh(points):
        d = np.linalg.norm(v[None, :, :] - points[:, None, :], axis=2).min(axis=1)
        return d < 1e-5

    for h in fields:
        heights = h["heights"]
        ny, nx = heights.shape[0] - 1, heights.shape[1] - 1
        lo, hi = h["min"], h["max"]
        xs = lo[0] + (hi[0] - lo[0]) * (np.arange(nx + 1, dtype=np.float32) / np.float32(nx))
        ys = lo[1] + (hi[1] - lo[1]) * (np.arange(ny + 1, dtype=np.float32) / np.float32(ny))
        gx, gy = np.meshgrid(xs, ys)  # gx[j, i] = xs[i], gy[j, i] = ys[j]
        pts = np.stack([gx, gy, heights], axis=-1).reshape(-1, 3).astype(np.float32)
        assert on_mesh(pts).all()
        if heights.shape[0] == heights.shape[1] and not np.array_equal(heights, heights.T):
            transposed = np.stack([gx, gy, heights.T], axis=-1).reshape(-1, 3)
            assert not on_mesh(transposed.astype(np.float32)).all()


# ---------------------------------------------------------------------------------------------
# determinism and the GIL


def test_same_seed_same_terrain_other_seed_differs(small):
    again = terraingen.generate(seed=3, grid=(6, 6))
    assert again == small
    for a, b in zip(again.mesh(), small.mesh()):
        np.testing.assert_array_equal(a, b)
    other = terraingen.generate(seed=4, grid=(6, 6))
    assert other != small


def test_pickle_makes_the_same_terrain(tmp_path):
    """A terrain pickles as how it was made (graded levels and courses too) and unpickles
    equal, with the same files."""
    for t in [
        terraingen.generate(seed=3, grid=(6, 6)),
        terraingen.generate(seed=8, grid=(5, 4), tile_size=1.0, level=1, levels=4),
        terraingen.course("tilted_roll", 0.2, second=0.25),
        terraingen.course("obstacle", 0.3, background="rough", seed=5),
    ]:
        copy = pickle.loads(pickle.dumps(t))
        assert copy == t and copy.course == t.course
        assert copy.metadata == t.metadata
    with pytest.raises(ValueError, match="recipe"):
        terraingen._native._from_recipe("{}")


def test_generate_releases_the_gil():
    """With forced GIL switches off (a 100 s switch interval), a Python thread that sleeps
    between ticks can only run while the main thread releases the GIL: during a native call,
    only if that call released it."""
    ticks = [0]
    stop = threading.Event()

    def tick():
        while not stop.is_set():
            ticks[0] += 1
            time.sleep(0.0005)  # releases the GIL; taking it back needs a free GIL

    interval = sys.getswitchinterval()
    sys.setswitchinterval(100.0)
    worker = threading.Thread(target=tick)
    try:
        worker.start()
        while ticks[0] == 0:
            time.sleep(0.001)
        before = ticks[0]
        terraingen.generate(seed=7, grid=(30, 30))
        during = ticks[0] - before
        # a call that keeps the GIL lets the thread tick at most once (when it returns)
        terraingen.tiles()  # warm; cheap
        before = ticks[0]
        held = sum(range(2_000_000))  # pure Python work, GIL held throughout
        while_held = ticks[0] - before
    finally:
        stop.set()
        sys.setswitchinterval(interval)
        worker.join()
    assert held > 0 and while_held <= 1, while_held
    assert during >= 3, during


# ---------------------------------------------------------------------------------------------
# errors


def cli_error(tmp_path, *args):
    """The message the CLI prints for a failing command (without `error: `)."""
    path = pathlib.Path(os.environ.get("TERRAINGEN_CLI") or
                        pathlib.Path(__file__).resolve().parents[2] / "target/release/terraingen")
    done = subprocess.run([str(path), *map(str, args)], cwd=tmp_path, capture_output=True,
                          text=True)
    assert done.returncode != 0
    return done.stderr.strip().removeprefix("error: ")


def test_errors_have_the_right_classes():
    assert issubclass(terraingen.TerrainGenError, ValueError)
    for name in ["ConfigError", "ParseError", "TilesError", "SolverError", "HeightfieldError",
                 "IoError", "ExportError", "BatchError", "PolicyError", "TooLargeError"]:
        assert issubclass(getattr(terraingen, name), terraingen.TerrainGenError), name
    assert issubclass(terraingen.FamilyError, terraingen.TilesError)
    assert issubclass(terraingen.IoError, OSError)


def test_empty_grid_is_a_config_error():
    with pytest.raises(terraingen.ConfigError) as e:
        terraingen.generate(grid=(0, 5))
    assert str(e.value).startswith("invalid config value grid = ")


def test_non_finite_tile_size_is_a_config_error():
    for bad in [float("nan"), float("inf"), -1.0]:
        with pytest.raises(terraingen.ConfigError) as e:
            terraingen.generate(grid=(3, 3), tile_size=bad)
        assert str(e.value).startswith("invalid config value tile_size = ")
        assert str(e.value).endswith(": a finite number greater than 0")


def test_unknown_config_field_is_a_config_error():
    with pytest.raises(terraingen.ConfigError) as e:
        terraingen.generate(config={"grid": [3, 3], "nope": 1})
    assert str(e.value).startswith("config dict: unknown field `nope`, expected one of `grid`")
    assert str(e.value).endswith("`sites`")  # no position in a JSON text the caller never saw
    with pytest.raises(terraingen.ConfigError, match=r"^config dict: invalid type: string"):
        terraingen.generate(config={"grid": "3x3"})
    with pytest.raises(terraingen.ConfigError, match=r"^config dict: unknown field `dens`"):
        terraingen.generate(config={"overhangs": {"dens": 0.1}})


def test_missing_config_file_is_an_io_error_with_the_clis_message(tmp_path, cli):
    missing = tmp_path / "missing.ron"
    with pytest.raises(terraingen.IoError) as e:
        terraingen.generate(config=missing)
    assert isinstance(e.value, OSError)
    assert str(e.value) == cli_error(tmp_path, "--config", missing, "--out", "x.obj")
    assert str(e.value).startswith(f"cannot read {missing}: ")


def test_malformed_config_file_is_a_parse_error_with_the_clis_message(tmp_path, cli):
    bad = tmp_path / "bad.ron"
    bad.write_text("(grid: (3, 3),\n tile_size: oops)\n")
    with pytest.raises(terraingen.ParseError) as e:
        terraingen.generate(config=bad)
    assert str(e.value) == cli_error(tmp_path, "--config", bad, "--out", "x.obj")
    assert str(e.value).startswith(f"{bad}:2:")


def test_config_file_value_out_of_range_has_the_clis_message(tmp_path, cli):
    bad = tmp_path / "bad.ron"
    bad.write_text("(tile_size: -1.0)\n")
    with pytest.raises(terraingen.ConfigError) as e:
        terraingen.generate(config=bad)
    assert str(e.value) == cli_error(tmp_path, "--config", bad, "--out", "x.obj")


def test_grid_over_the_tile_budget_is_a_config_error():
    with pytest.raises(terraingen.ConfigError) as e:
        terraingen.generate(grid=(2000, 2000))
    assert str(e.value).startswith("invalid config value grid = 2000x2000: ")
    assert "1,000,000 tiles" in str(e.value)


def test_export_errors(small, tmp_path):
    with pytest.raises(terraingen.ExportError, match="unknown output format `fbx`"):
        small.save(tmp_path, formats="fbx")
    with pytest.raises(terraingen.ExportError, match="unknown output format"):
        small.save(tmp_path / "t.fbx")
    with pytest.raises(terraingen.TooLargeError):
        small.heightmap(1e-5)
    with pytest.raises(ValueError, match="plain file name"):
        small.save(tmp_path, formats="obj", name="../up")
    assert not any(tmp_path.iterdir())


def test_unwritable_folder_is_an_io_error(small, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(terraingen.IoError) as e:
        small.save(blocker / "sub", formats="obj")
    assert str(e.value).startswith(f"cannot write {blocker / 'sub'}")


def test_missing_tiles_folder_is_an_io_error(tmp_path):
    with pytest.raises(terraingen.IoError):
        terraingen.generate(grid=(3, 3), tiles=tmp_path / "none")


def test_bad_config_type_is_a_type_error():
    with pytest.raises(TypeError, match="config must be"):
        terraingen.generate(config=42)


def test_levels_are_checked():
    with pytest.raises(terraingen.ConfigError, match="level"):
        terraingen.generate(grid=(3, 3), level=3, levels=3)
    with pytest.raises(terraingen.ConfigError, match="together"):
        terraingen.generate(grid=(3, 3), level=1)


# ---------------------------------------------------------------------------------------------
# tile library


def test_tiles_equals_the_clis_json(cli, tmp_path):
    out = cli("tiles", "--json", cwd=tmp_path).stdout
    assert terraingen.tiles() == json.loads(out)
    assert terraingen.tiles()["total"] == 1570


# ---------------------------------------------------------------------------------------------
# courses and batches


def test_courses_list_the_grids_in_the_clis_order(cli, tmp_path):
    everything = terraingen.courses()
    paper = terraingen.courses("paper")
    assert len(everything) == 73 and len(paper) == 30
    assert everything[:30] == paper
    assert [c["kind"] for c in terraingen.courses("obstacle")] == ["obstacle"] * 8
    assert len(terraingen.courses(["tilted_roll", "obstacle"])) == 17
    # the names are the stems `course --all` writes
    cli("course", "--all", "--kind", "tilted_pitch", "--formats", "meta", "--out", "all/",
        cwd=tmp_path)
    manifest = json.loads((tmp_path / "all" / "manifest.json").read_text())
    assert [c["name"] for c in manifest["courses"]] == [
        c["name"] for c in terraingen.courses("tilted_pitch")
    ]
    with pytest.raises(terraingen.ConfigError, match="course kind"):
        terraingen.courses("stairs")


@pytest.mark.parametrize(
    "args",
    [
        dict(kind="obstacle", value=0.2),
        dict(kind="combined", value=0.4, background="rough", seed=7),
        dict(kind="narrow_opening", value=0.5, second=0.3),
        dict(kind="procedural", value=3),
    ],
)
def test_course_equals_the_cli(cli, tmp_path, args):
    flags = ["--kind", args["kind"], "--value", args["value"]]
    if "second" in args:
        flags += ["--second", args["second"]]
    if "background" in args:
        flags += ["--background", args["background"], "--seed", args["seed"]]
    cli("course", *flags, "--formats", "mjcf,obj,meta", "--out", "cli/", cwd=tmp_path)
    t = terraingen.course(**args)
    written = t.save(tmp_path / "py", formats=["mjcf", "obj", "meta"])
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    name = pathlib.Path(written[-1]).stem
    assert t.course["name"] == name and t.course["kind"] == args["kind"]
    np.testing.assert_array_equal(t.spawns[0], np.float32(t.course["start"]))
    np.testing.assert_array_equal(t.goals[0], np.float32(t.course["goal"]))
    assert t.metadata["course"] == t.course


def test_write_courses_equals_course_all(cli, tmp_path):
    cli("course", "--all", "--kind", "obstacle", "--formats", "mjcf,meta", "--background",
        "rough", "--seed", 2, "--out", "cli/", cwd=tmp_path)
    manifest = terraingen.write_courses(tmp_path / "py", which="obstacle",
                                        formats=["mjcf", "meta"], background="rough", seed=2)
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    assert [c["name"] for c in manifest["courses"]] == [
        c["name"] for c in terraingen.courses("obstacle", background="rough", seed=2)
    ]


def test_course_errors_are_the_crates():
    with pytest.raises(terraingen.ConfigError, match="second"):
        terraingen.course("tilted_pitch", 0.4)
    with pytest.raises(terraingen.ConfigError):
        terraingen.course("obstacle", -1.0)
    with pytest.raises(terraingen.ConfigError, match="course kind"):
        terraingen.course("stairs", 0.2)


def test_batch_equals_the_cli(cli, tmp_path):
    cli("batch", "--count", 3, "--seed", 4, "--grid", "4x3", "--levels", 2, "--formats",
        "obj,meta", "-j", 1, "--out", "cli/", cwd=tmp_path)
    entries = terraingen.batch(3, 4, tmp_path / "py", grid=(4, 3), levels=2,
                               formats="obj,meta", jobs=2)
    assert files_of(tmp_path / "py") == files_of(tmp_path / "cli")
    assert [e["index"] for e in entries] == [0, 1, 2]
    assert [e["level"] for e in entries] == [0, 1, 0]
    # terrain k is generate(seed=batch_seed(s, k), level=k % n, levels=n)
    for k in range(3):
        assert entries[k]["seed"] == terraingen.batch_seed(4, k)
        t = terraingen.generate(seed=terraingen.batch_seed(4, k), grid=(4, 3), level=k % 2,
                                levels=2)
        t.save(tmp_path / "one", formats="obj", name=f"terrain_{k:06}")
        assert (tmp_path / "one" / f"terrain_{k:06}.obj").read_bytes() == (
            tmp_path / "cli" / f"terrain_{k:06}.obj").read_bytes()
    # the same call again resumes: nothing to do, same entries
    assert terraingen.batch(3, 4, tmp_path / "py", grid=(4, 3), levels=2,
                            formats="obj,meta") == entries
    # other parameters into the same folder are refused
    with pytest.raises(terraingen.BatchError, match="other parameters"):
        terraingen.batch(3, 5, tmp_path / "py", grid=(4, 3), levels=2, formats="obj,meta")


def test_sharded_batch_merges_to_the_unsharded_manifest(tmp_path):
    whole = terraingen.batch(4, 1, tmp_path / "whole", grid=(3, 3), formats="meta")
    for i in range(2):
        part = terraingen.batch(4, 1, tmp_path / "parts", grid=(3, 3), formats="meta",
                                shard=(i, 2))
        assert [e["index"] for e in part] == [k for k in range(4) if k % 2 == i]
    merged = terraingen.merge(tmp_path / "parts")
    assert pathlib.Path(merged).read_bytes() == (tmp_path / "whole" / "manifest.jsonl").read_bytes()
    assert len(whole) == 4
    with pytest.raises(terraingen.ConfigError, match="shard"):
        terraingen.batch(4, 1, tmp_path / "bad", grid=(3, 3), shard="2/2")


def test_level_grades_the_config():
    easy = terraingen.generate(seed=1, grid=(4, 4), level=0, levels=5)
    assert easy.config["max_riser"] == 0.05
    assert easy.config["overhangs"]["clearance"][0] == easy.config["overhangs"]["clearance"][1]
    top = terraingen.generate(seed=1, grid=(4, 4), level=4, levels=5)
    assert top == terraingen.generate(seed=1, grid=(4, 4))


# ---------------------------------------------------------------------------------------------
# the type stubs


def test_stubs_match_the_module():
    """terraingen/_native.pyi declares every runtime name with its real signature (mypy's
    stubtest; needs `pip install mypy`)."""
    pytest.importorskip("mypy.stubtest")
    allow = pathlib.Path(__file__).with_name("stubtest-allowlist.txt")
    done = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "terraingen._native", "--allowlist", str(allow)],
        capture_output=True, text=True, cwd=pathlib.Path(__file__).parent,
    )
    assert done.returncode == 0, done.stdout + done.stderr
