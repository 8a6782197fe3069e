"""terraingen.train: the student network, its ONNX export, DAgger's replay and a smoke run whose
exported policy the harness (the CLI's `eval`) runs."""

import csv
import json
import pathlib
import subprocess
import sys

import numpy as np
import pytest

torch = pytest.importorskip("torch", reason="torch (the train extra) is not installed")
pytest.importorskip("onnxscript", reason="onnxscript (the train extra) is not installed")
onnx = pytest.importorskip("onnx", reason="onnx (the train extra) is not installed")

from terraingen.train import dagger  # noqa: E402
from terraingen.train.student import PROPRIO, SMOKE, VOXELS, Student, export_onnx  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parents[2]
LOW = [-1.0, -0.5, -1.0, -0.4, -0.4, 0.25]
HIGH = [1.0, 0.5, 1.0, 0.4, 0.4, 0.60]


def _student(seed=0):
    torch.manual_seed(seed)
    return Student(SMOKE, LOW, HIGH).eval()


def _inputs(b, t, seed=1):
    g = torch.Generator().manual_seed(seed)
    vox = (torch.rand(b, t, *VOXELS, generator=g) < 0.1).float()
    prop = torch.randn(b, t, PROPRIO, generator=g)
    return vox, prop


def test_forward_over_a_sequence_equals_stepping_with_resets():
    """Training's sequence forward (truncated BPTT, state zeroed where an episode starts) is the
    exported step, step by step."""
    s = _student()
    vox, prop = _inputs(3, 7)
    first = torch.zeros(3, 7)
    first[1, 4] = 1.0
    first[2, 0] = 1.0
    h0 = torch.randn(SMOKE.layers, 3, SMOKE.hidden)
    with torch.no_grad():
        cmd, recon, h_end = s(vox, prop, first, h0)
        h = h0
        for k in range(7):
            h = h * (1 - first[:, k]).view(1, 3, 1)
            c, h = s.step(vox[:, k].unsqueeze(1), prop[:, k], h)
            assert torch.allclose(c, cmd[:, k] * s.act_half + s.act_mid, atol=1e-5)
        assert torch.allclose(h, h_end, atol=1e-5)
    assert recon.shape == (3, 7, 128)


def test_the_exported_graph_computes_what_torch_computes(tmp_path):
    """onnx's reference evaluator runs the exported file (three steps, h_out fed back) to the
    same commands as the torch module, within the robot's limits' scale."""
    from onnx.reference import ReferenceEvaluator

    s = _student()
    path = tmp_path / "s.onnx"
    export_onnx(s, path)
    model = onnx.load(path)
    onnx.checker.check_model(model)
    assert [i.name for i in model.graph.input] == ["voxels", "proprio", "h_in"]
    assert [o.name for o in model.graph.output] == ["command", "h_out"]
    ref = ReferenceEvaluator(model)
    vox, prop = _inputs(1, 3)
    h_t = s.initial_state(1)
    h_o = h_t.numpy()
    for k in range(3):
        with torch.no_grad():
            c_t, h_t = s.step(vox[:, k].unsqueeze(1), prop[:, k], h_t)
        c_o, h_o = ref.run(None, {"voxels": vox[:, k].unsqueeze(1).numpy(), "proprio": prop[:, k].numpy(), "h_in": h_o})
        np.testing.assert_allclose(c_o, c_t.numpy(), atol=1e-4)
        np.testing.assert_allclose(h_o, h_t.numpy(), atol=1e-4)


def test_replay_dropout_removes_only_occupied_voxels_at_its_rate():
    r = dagger.Replay(8, 4, 2, 16)
    rng = np.random.default_rng(0)
    vox = rng.integers(0, 256, size=(4, 8, dagger.VOXEL_BYTES), dtype=np.uint8)
    z = np.zeros
    r.add(vox, z((4, 8, PROPRIO), np.float32), z((4, 8), np.float32), z((4, 8, 6), np.float32),
          z((4, 8, 128), np.float32), z((2, 8, 16), np.float32))
    before = np.unpackbits(vox.swapaxes(0, 1), axis=-1).reshape(8, 4, *VOXELS)
    got, *_ = r.sample(np.random.default_rng(1), 8, dropout=(2,))
    got = got.numpy().astype(np.uint8)
    assert np.all(got <= before), "dropout never adds occupancy"
    kept = got.sum() / before.sum()
    assert 0.72 < kept < 0.78, f"2^-2 of the occupied voxels dropped, kept {kept:.3f}"
    same, *_ = r.sample(np.random.default_rng(1), 8, dropout=(0,))
    assert np.array_equal(same.numpy().astype(np.uint8), before)
    assert np.array_equal(r.vox[:8], vox.swapaxes(0, 1)), "sampling leaves the replay unchanged"


@pytest.fixture(scope="module")
def smoke_runs(tmp_path_factory):
    outs = []
    for k in range(2):
        out = tmp_path_factory.mktemp(f"smoke{k}")
        dagger.train(dagger.smoke_config(), out, progress=False)
        outs.append(out)
    return outs


def test_a_smoke_run_writes_its_files_and_log(smoke_runs):
    out = smoke_runs[0]
    cfg = dagger.smoke_config()
    for f in ("student.onnx", "student.pt", "train_log.csv", "training.json", "checkpoints/last.pt"):
        assert (out / f).is_file(), f
    rows = list(csv.DictReader(open(out / "train_log.csv")))
    assert [int(r["iteration"]) for r in rows] == list(range(1, cfg.iterations + 1))
    assert int(rows[-1]["env_steps"]) == cfg.iterations * cfg.num_envs * cfg.seq_len
    assert all(np.isfinite(float(r["loss_action"])) for r in rows)
    summary = json.loads((out / "training.json").read_text())
    assert summary["config"]["iterations"] == cfg.iterations
    assert [e["iteration"] for e in summary["evals"]] == [3, 6]
    assert summary["heldout_teacher"]["episodes"] == cfg.eval_envs
    s = dagger.load(out / "student.pt")
    assert s.cfg == cfg.student


def test_a_smoke_run_is_deterministic(smoke_runs):
    """Same seed and config: the same log (but wall time) and the same weights."""
    a, b = smoke_runs
    def log(p):
        return [{k: v for k, v in r.items() if k != "wall_s"} for r in csv.DictReader(open(p / "train_log.csv"))]
    assert log(a) == log(b)
    wa = torch.load(a / "student.pt", weights_only=False)["student"]
    wb = torch.load(b / "student.pt", weights_only=False)["student"]
    assert wa.keys() == wb.keys()
    assert all(torch.equal(wa[k], wb[k]) for k in wa)
    # and the same ONNX bytes: no source path or other run-specific text in the file
    assert (a / "student.onnx").read_bytes() == (b / "student.onnx").read_bytes()


def test_the_exported_file_names_no_source_path(tmp_path):
    path = tmp_path / "s.onnx"
    export_onnx(_student(), path)
    data = path.read_bytes()
    assert b"stack_trace" not in data and str(REPO).encode() not in data


def test_the_harness_runs_the_smoke_student(smoke_runs, cli, tmp_path):
    done = cli("eval", "--policy", smoke_runs[0] / "student.onnx", "--courses", "obstacle,procedural",
               "--trials", "1", "--config", REPO / "policies" / "ci_eval.ron", "-o", "e", cwd=tmp_path)
    results = json.loads((tmp_path / "e" / "results.json").read_text())
    assert len(results["cells"]) == 4, done.stdout
    assert sum(sum(c["outcomes"].values()) for c in results["cells"]) == 4


def test_the_train_command_refuses_bad_arguments(tmp_path):
    for args, what in ((["--iterations", "0"], "--iterations 0"), (["--seed", "-1"], "--seed -1")):
        done = subprocess.run([sys.executable, "-m", "terraingen.train", "--out", str(tmp_path), *args],
                              capture_output=True, text=True)
        assert done.returncode == 2
        assert what in done.stderr
    assert not any(tmp_path.iterdir()), "nothing written"
    missing = tmp_path / "no-such-terraingen"
    done = subprocess.run([sys.executable, "-m", "terraingen.train", "--out", str(tmp_path / "o"),
                           "--table", str(tmp_path / "card"), "--cli", str(missing)],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert str(missing) in done.stderr, done.stderr
    assert not any(tmp_path.iterdir()), "refused before training: nothing written"


def test_an_interrupted_write_leaves_the_previous_file(tmp_path):
    path = tmp_path / "student.pt"
    path.write_text("previous")

    def fails(p):
        p.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        dagger.atomic(path, fails)
    assert path.read_text() == "previous"
    assert [p.name for p in tmp_path.iterdir()] == ["student.pt"], "no temporary left"
    dagger.atomic(path, lambda p: p.write_text("new"))
    assert path.read_text() == "new"


def test_the_export_example_runs(tmp_path):
    path = tmp_path / "x.onnx"
    done = subprocess.run([sys.executable, str(REPO / "examples" / "export_policy.py"), str(path), "--small"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "inputs voxels [1, 1, 32, 32, 32], proprio [1, 19], h_in [2, 1, 16]" in done.stdout
    assert path.stat().st_size > 10_000
