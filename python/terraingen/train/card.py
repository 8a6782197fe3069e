"""The model card of a trained student: its evaluation tables, by terraingen's own harness.

``python -m terraingen.train.card --policy DIR/student.onnx --training DIR/training.json
--out policies/`` copies the policy, ``training.json`` and ``train_log.csv`` into ``OUT`` and
runs the ``terraingen`` CLI (``--cli``, ``$TERRAINGEN_CLI``,
``<repo>/target/release/terraingen`` or ``terraingen`` on the PATH) for:

1. the **full table**: ``builtin:high``, ``builtin:low``, ``builtin:teacher`` and the student on
   every grid (``--courses all``, default trials and seed), written to ``OUT/eval/``
   (``results.md``, ``results.csv``, ``heatmap.png``; ``results.json`` is left out of the
   copy, it holds every episode);
2. the **robustness tables**: the student alone with the sensor noise doubled
   (``robust_noise_x2.ron``) and with 20 % voxel dropout (``robust_dropout20.ron``);
3. the **CI table**: the student on ``ci_eval.ron``'s few cells per grid, few trials — what
   ``tests/student.rs`` reruns in CI and compares against this card;

and writes ``OUT/student.json``: architecture, inputs and outputs, the training config and
summary (steps, wall time, seed, git revision) and the tables (per cell: success rate and its
95 % Wilson interval).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from .dagger import atomic

REPO = Path(__file__).resolve().parents[3]
POLICIES = REPO / "policies"
BASELINES = ["builtin:high", "builtin:low", "builtin:teacher"]


def find_cli(given=None) -> str:
    """The terraingen binary (module docs for the search order); a ``given`` path that is not
    a file is an error, never replaced by another binary."""
    if given is not None:
        if Path(given).is_file():
            return str(given)
        raise FileNotFoundError(f"--cli {given}: no such file (the terraingen binary)")
    for c in (os.environ.get("TERRAINGEN_CLI"), REPO / "target" / "release" / "terraingen"):
        if c and Path(c).is_file():
            return str(c)
    found = shutil.which("terraingen")
    if found:
        return found
    raise FileNotFoundError(
        "the terraingen CLI was not found: run `cargo build --release` at the repository root, "
        "or give --cli / TERRAINGEN_CLI"
    )


def run_eval(cli: str, policies, out: Path, extra=()) -> dict:
    """Runs ``terraingen eval`` and returns its results.json (parsed) and wall time."""
    args = [cli, "eval", *[a for p in policies for a in ("--policy", str(p))], "--courses", "all",
            "--out", str(out), *extra]
    t = time.time()
    subprocess.run(args, check=True, stdout=subprocess.DEVNULL)
    results = json.loads((out / "results.json").read_text())
    results["wall_s"] = round(time.time() - t, 1)
    return results


def cells(results: dict, policy_name=None) -> list:
    """Per cell: policy, kind, value (and second), success rate and interval, feasibility."""
    rows = []
    names = results["policies"]
    for c in results["cells"]:
        course = results["courses"][c["course"]]
        name = names[c["policy"]]
        if policy_name is not None and name != policy_name:
            continue
        rows.append(dict(
            policy=name, kind=course["kind"], value=course["value"],
            **({"second": course["second"]} if "second" in course else {}),
            success=round(c["success_rate"], 4), ci_low=round(c["ci_low"], 4),
            ci_high=round(c["ci_high"], 4), feasible=c["feasible"],
        ))
    return rows


def by_grid(rows: list) -> dict:
    """Mean success per policy and grid kind, and overall."""
    out: dict = {}
    for r in rows:
        out.setdefault(r["policy"], {}).setdefault(r["kind"], []).append(r["success"])
    return {p: {**{k: round(sum(v) / len(v), 4) for k, v in g.items()},
                "overall": round(sum(sum(v) for v in g.values()) / sum(len(v) for v in g.values()), 4)}
            for p, g in out.items()}


PAPER = ("overhanging", "obstacle", "combined")


def step_cost(cli: str, policy, tmp: Path) -> dict:
    """Wall time per policy step in the harness on one thread (the CI table's cells,
    ``ci_eval.ron``, 2 trials):
    the student (its noisy voxels, proprio and tract's forward pass included) and
    ``builtin:high`` in the same run, and their ratio."""
    out = {}
    for name, p in (("student", policy), ("builtin:high", "builtin:high")):
        r = run_eval(cli, [p], tmp / f"cost-{name.replace(':', '-')}",
                     ("--trials", "2", "-j", "1", "--config", str(POLICIES / "ci_eval.ron")))
        steps = sum(round(e["time"] * r["config"]["episode"]["policy_rate"]) for c in r["cells"] for e in c["episodes"])
        out[name] = dict(steps=steps, wall_s=r["wall_s"], ms_per_step=round(1000 * r["wall_s"] / max(1, steps), 4))
    out["ratio"] = round(out["student"]["ms_per_step"] / max(1e-9, out["builtin:high"]["ms_per_step"]), 1)
    return out


def goals(full_cells: list, student: str, robust: dict) -> dict:
    """Issue 12's goals, measured: the student within 5 points of the teacher on every cell of
    the paper's three grids and above both baselines wherever the teacher is; within 5 points
    of the teacher overall on the procedural set; and under 10 points lost overall with the
    noise doubled or 20 % voxel dropout."""
    cell = {}
    for r in full_cells:
        cell[(r["policy"], r["kind"], r["value"], r.get("second"))] = r["success"]
    keys = sorted({k[1:] for k in cell}, key=lambda k: (k[0], k[1], k[2] or 0))
    off, below = [], []
    for k in keys:
        if k[0] not in PAPER:
            continue
        st, te = cell[(student, *k)], cell[("builtin:teacher", *k)]
        hi, lo = cell[("builtin:high", *k)], cell[("builtin:low", *k)]
        if abs(st - te) > 0.05:
            off.append(dict(kind=k[0], value=k[1], student=st, teacher=te))
        if te > max(hi, lo) and st <= max(hi, lo):
            below.append(dict(kind=k[0], value=k[1], student=st, high=hi, low=lo, teacher=te))
    proc = [k for k in keys if k[0] == "procedural"]
    mean = lambda p, ks: sum(cell[(p, *k)] for k in ks) / max(1, len(ks))  # noqa: E731
    overall = mean(student, keys)
    return dict(
        paper_cells=sum(k[0] in PAPER for k in keys),
        paper_cells_off_teacher_by_more_than_5_points=off,
        paper_cells_not_above_both_baselines_where_the_teacher_is=below,
        procedural_student=round(mean(student, proc), 4),
        procedural_teacher=round(mean("builtin:teacher", proc), 4),
        overall_student=round(overall, 4),
        overall_teacher=round(mean("builtin:teacher", keys), 4),
        robustness_loss_points={k: round(100 * (overall - v["by_grid"]["overall"]), 1) for k, v in robust.items()},
    )


def make_card(policy: Path, training: Path, out: Path, cli=None, trials=None) -> dict:
    """Runs the tables and writes ``out/student.json`` (module docs); returns the card."""
    cli = find_cli(cli)
    out.mkdir(parents=True, exist_ok=True)
    summary = json.loads(training.read_text())
    # the card's folder holds the policy and the run's log beside the card
    for src, dst in ((policy, out / "student.onnx"), (training, out / "training.json"),
                     (training.parent / "train_log.csv", out / "train_log.csv")):
        if src.resolve() != dst.resolve():
            shutil.copy(src, dst)
    policy = out / "student.onnx"
    try:
        policy = policy.resolve().relative_to(Path.cwd().resolve())
    except ValueError:
        pass
    extra = ("--trials", str(trials)) if trials else ()
    name = str(policy)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        full = run_eval(cli, [*BASELINES, policy], tmp / "full", extra)
        (out / "eval").mkdir(exist_ok=True)
        for f in ("results.md", "results.csv", "heatmap.png"):
            shutil.copy(tmp / "full" / f, out / "eval" / f)
        robust = {}
        for label, cfg in (("noise_x2", "robust_noise_x2.ron"), ("dropout20", "robust_dropout20.ron")):
            r = run_eval(cli, [policy], tmp / label, (*extra, "--config", str(POLICIES / cfg)))
            robust[label] = dict(config=f"policies/{cfg}", wall_s=r["wall_s"], by_grid=by_grid(cells(r))[name],
                                 cells=cells(r))
        ci = run_eval(cli, [policy], tmp / "ci", ("--trials", "4", "--config", str(POLICIES / "ci_eval.ron")))
        cost = step_cost(cli, policy, tmp)
    full_cells = cells(full)
    card = dict(
        name="terraingen student",
        file=policy.name,
        description=("High-level navigation student of Miki et al. 2024 distilled by DAgger from "
                     "terraingen's built-in privileged teacher on random WFC terrains with overhangs"),
        architecture=dict(
            voxel_encoder="3 x (Conv3d, LayerNorm over channels, ELU): 32^3 -> 8^3 -> 4^3 -> 2^3, then Linear + LayerNorm + ELU",
            belief_encoder="GRU, input latent + normalised proprio",
            belief_decoder="MLP from the belief state to the 128-ray spherical scan (auxiliary loss, not exported)",
            head="MLP to the 6D command in [-1, 1], mapped onto the robot's limits",
            sizes=summary["config"]["student"], parameters=summary["parameters"],
        ),
        inputs=dict(voxels=[1, 1, 32, 32, 32], proprio=[1, 19],
                    h_in=[summary["config"]["student"]["layers"], 1, summary["config"]["student"]["hidden"]]),
        outputs=dict(command=[1, 6], h_out=[summary["config"]["student"]["layers"], 1, summary["config"]["student"]["hidden"]]),
        training=dict(
            command="python -m terraingen.train --out out/train --table policies/",
            method="DAgger (beta-mixture of teacher and student actions), truncated BPTT, action MSE + ray reconstruction MSE",
            config=summary["config"], env_steps=summary["env_steps"], wall_s=summary["wall_s"],
            git_revision=summary["git_revision"], torch=summary["torch"], python=summary["python"],
            machine=summary["machine"], heldout_evals=summary["evals"],
            heldout_teacher=summary["heldout_teacher"],
        ),
        eval=dict(command=f"terraingen eval --policy {' --policy '.join(BASELINES)} --policy policies/{policy.name} --courses all",
                  trials=full["trials"], seed=full["seed"], wall_s=full["wall_s"],
                  by_grid=by_grid(full_cells), cells=full_cells),
        robustness=robust,
        goals=goals(full_cells, name, robust),
        step_cost=cost,
        ci_table=dict(command=f"terraingen eval --policy policies/{policy.name} --courses all --trials 4 --config policies/ci_eval.ron",
                      trials=4, cells=cells(ci)),
    )
    atomic(out / "student.json", lambda p: p.write_text(json.dumps(card, indent=1) + "\n"))
    atomic(out / "README.md", lambda p: p.write_text(readme(card)))
    return card


GRIDS = ("overhanging", "obstacle", "combined", "tilted_pitch", "tilted_roll", "narrow_opening", "procedural")


def grid_table(by: dict, policies) -> str:
    """A markdown table: mean success (%) per grid (rows) and policy (columns)."""
    head = "| grid | " + " | ".join(f"`{p}`" for p in policies) + " |\n"
    head += "| --- |" + " ---: |" * len(policies) + "\n"
    rows = "".join(
        f"| {g} | " + " | ".join(f"{100 * by[p].get(g, float('nan')):.0f}" for p in policies) + " |\n"
        for g in (*GRIDS, "overall")
    )
    return head + rows


def readme(card: dict) -> str:
    """``policies/README.md``: what the files are, how to reproduce them, the tables."""
    t, e, g = card["training"], card["eval"], card["goals"]
    student = [p for p in e["by_grid"] if not p.startswith("builtin:")][0]
    policies = [*BASELINES, student]
    robust = {k: v["by_grid"]["overall"] for k, v in card["robustness"].items()}
    off = g["paper_cells_off_teacher_by_more_than_5_points"]
    below = g["paper_cells_not_above_both_baselines_where_the_teacher_is"]
    return f"""# The shipped student policy

Written by `python -m terraingen.train.card` (do not edit by hand; rerun it).

- `student.onnx`: the high-level student (ONNX, opset 18; README "ONNX policies"): noisy
  32 x 32 x 32 voxels + proprio -> the 6D command, GRU state `h_in`/`h_out`
  {card["inputs"]["h_in"]}; {card["architecture"]["parameters"]:,} parameters.
- `student.json`: its model card: architecture, inputs, training config and summary, every
  table below cell by cell with 95 % Wilson intervals, the goals as measured.
- `training.json`, `train_log.csv`: the training run's summary and per-iteration log.
- `eval/`: the full table's `results.md`, `results.csv` and `heatmap.png`.
- `ci_eval.ron`, `robust_noise_x2.ron`, `robust_dropout20.ron`: the eval configs of the CI
  table (`tests/student.rs`) and of the robustness tables.

## Reproduce

```sh
pip install ".[train]"                 # torch, onnx, onnxscript, tqdm; gymnasium
cargo build --release                  # the terraingen CLI, for the tables
python -m terraingen.train --out out/train --table policies/
```

Training: {t["method"]}; {t["config"]["iterations"]} iterations, {t["env_steps"]:,} env steps,
{t["wall_s"] / 60:.0f} min wall on {t["machine"]} (shared with other work), seed
{t["config"]["seed"]}, git revision `{t["git_revision"]}`, torch {t["torch"]}. Terrains: random
WFC terrains with overhangs ({t["config"]["terrains"]}), never the benchmark courses.
Held-out procedural set during training (master seed {t["config"]["eval_seed"]}, one episode
per env): last student success {100 * t["heldout_evals"][-1]["success"]:.0f} %, teacher
{100 * t["heldout_teacher"]["success"]:.0f} %.

## Full table

`{e["command"]}` ({e["trials"]} trials per cell, seed {e["seed"]}; {e["wall_s"]:.0f} s): mean
success rate per grid, %, per policy (every cell with its interval: `eval/results.md`).

{grid_table(e["by_grid"], policies)}
![heatmap](eval/heatmap.png)

## Goals (issue 12), as measured

- Paper's three grids ({g["paper_cells"]} cells): the student is within 5 points of the teacher
  on {g["paper_cells"] - len(off)} of them; where the teacher beats both baselines, the student
  does not on {len(below)} cells.
- Procedural set: student {100 * g["procedural_student"]:.0f} %, teacher
  {100 * g["procedural_teacher"]:.0f} %.
- Overall: student {100 * g["overall_student"]:.0f} %, teacher {100 * g["overall_teacher"]:.0f} %.
- Harness step cost, one thread: student {card["step_cost"]["student"]["ms_per_step"]} ms
  (noisy voxels and tract included), `builtin:high` {card["step_cost"]["builtin:high"]["ms_per_step"]} ms.
- Robustness (student alone, same trials): overall {", ".join(f"{k} {100 * v:.0f} %" for k, v in robust.items())}
  (points lost: {g["robustness_loss_points"]}).
"""


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m terraingen.train.card", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--policy", type=Path, required=True, help="the student's ONNX file")
    p.add_argument("--training", type=Path, required=True, help="training.json of the run")
    p.add_argument("--out", type=Path, default=POLICIES, help="folder of the card (default policies/)")
    p.add_argument("--cli", default=None, help="the terraingen binary")
    p.add_argument("--trials", type=int, default=None, help="trials of the full table (default: eval's)")
    a = p.parse_args(argv)
    for f in (a.policy, a.training):
        if not f.is_file():
            p.error(f"{f}: no such file")
    card = make_card(a.policy, a.training, a.out, a.cli, a.trials)
    print(json.dumps(card["eval"]["by_grid"], indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
