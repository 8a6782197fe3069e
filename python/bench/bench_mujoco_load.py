"""MuJoCo end to end for a large world, in one run: our MJCF file -> MjModel, our terrain ->
MjSpec -> MjModel (terraingen.mujoco), and mjlab's rough terrain (ROUGH_TERRAINS_CFG: 10 x 20
tiles of 8 m, 12 800 m^2, its seed set to --seed so that every round makes the same terrain)
generated and compiled, for the same area (80 x 40 tiles of 2 m).

    python python/bench/bench_mujoco_load.py [--repeat 9]

Then mj_step's rate with 50 free boxes dropped on each model (the merged file against the
unmerged `--mjcf-names` one, and mjlab's). Needs mujoco and the terraingen package; the mjlab row needs mjlab, installed as lightly as
it goes: `pip install --no-deps mjlab scipy` (its terrain generator needs only mujoco, numpy
and scipy; its package __init__ imports its whole RL stack, which this script skips by loading
mjlab's modules without it, and torch, whose `torch.jit.script` mjlab's math module calls at
import and which torch 2.16 no longer has: a no-op stands in for it). Without mjlab the row says
so. The rows are timed in rounds, each round calling every row once in turn (the host's speed
drifts over seconds); prints each row's median over the rounds and its ratio to mjlab's, and our
generate + write + load over mjlab's round by round.
"""

import argparse
import copy
import importlib.util
import os
import statistics
import sys
import tempfile
import time
import types

import mujoco

import terraingen
from terraingen.mujoco import to_model


def mjlab_rough():
    """mjlab's rough terrain generator and config, or None with the reason."""
    spec = importlib.util.find_spec("mjlab")
    if spec is None:
        return None, "mjlab is not installed (pip install --no-deps mjlab scipy)"
    try:
        import torch

        if not hasattr(torch.jit, "script"):
            torch.jit.script = lambda f: f
    except ImportError:
        return None, "mjlab's modules import torch (pip install torch)"
    # mjlab's terrain entity imports its GPU simulator (mujoco_warp, warp) for type names only;
    # where they are not installed, placeholders stand in (the generator never calls them)
    for name in ("warp", "mujoco_warp"):
        if importlib.util.find_spec(name) is None:
            placeholder = types.ModuleType(name)
            placeholder.__getattr__ = lambda attr: type(attr, (), {})
            sys.modules[name] = placeholder
    root = spec.submodule_search_locations[0]
    stub = types.ModuleType("mjlab")
    stub.__path__ = [root]
    sys.modules["mjlab"] = stub
    try:
        from mjlab.terrains.config import ROUGH_TERRAINS_CFG
        from mjlab.terrains.terrain_generator import TerrainGenerator
    except Exception as e:  # noqa: BLE001 - report any import failure as the row's reason
        return None, f"mjlab's terrain modules do not import: {e!r}"
    return (TerrainGenerator, ROUGH_TERRAINS_CFG), None


def timed(f, repeat):
    times, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        times.append(time.perf_counter() - t)
    return statistics.median(times), out


def step_rate(spec, steps):
    """mj_step calls per second of `spec` with 50 free 0.2 m boxes dropped from 3 m above the
    highest geom on a 10 x 5 grid over the geoms' extent (they fall, land and settle)."""
    m = spec.compile()
    lo = (m.geom_pos - m.geom_rbound[:, None]).min(axis=0)
    hi = (m.geom_pos + m.geom_rbound[:, None]).max(axis=0)
    for i in range(50):
        fx, fy = (i % 10 + 0.5) / 10, (i // 10 + 0.5) / 5
        body = spec.worldbody.add_body(pos=[lo[0] + fx * (hi[0] - lo[0]),
                                            lo[1] + fy * (hi[1] - lo[1]), hi[2] + 3.0])
        body.add_freejoint()
        body.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.1])
    m = spec.compile()
    d = mujoco.MjData(m)
    t = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(m, d)
    return steps / (time.perf_counter() - t)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=9, help="rounds")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--steps", type=int, default=2000, help="mj_step calls per stepping row")
    args = ap.parse_args()
    rows = []
    rates = []  # (label, mj_step/s)
    mj, why = mjlab_rough()
    area = 160.0 * 80.0
    tmp = tempfile.TemporaryDirectory()
    d = tmp.name
    paths = {names: os.path.join(d, f"t{int(names)}.xml") for names in (False, True)}
    terrain = terraingen.generate(seed=args.seed, grid=(80, 40), tile_size=2.0)

    # The host's speed drifts over seconds, so the rows are timed in rounds, one call of each
    # per round in turn, and each row's median is taken over the rounds: every ratio compares
    # calls made at the same moments.
    steps = {}
    if mj:
        gen, cfg = mj
        # mjlab draws a new random terrain per call unless its config has a seed: fixed here
        # (to --seed), so every round times the same terrain (its geom count varied by a
        # third between calls otherwise)
        cfg = copy.copy(cfg)
        cfg.seed = args.seed

        def mjlab_model():
            spec = mujoco.MjSpec()
            gen(cfg).compile(spec)
            return spec.compile()

        steps["mjlab"] = mjlab_model
    for names in (False, True):
        steps[("generate", names)] = lambda: terraingen.generate(seed=args.seed, grid=(80, 40),
                                                                  tile_size=2.0)
        steps[("write", names)] = (lambda n: lambda: terrain.save(paths[n], mjcf_names=n))(names)
        steps[("load", names)] = (lambda n: lambda: mujoco.MjModel.from_xml_path(paths[n]))(names)
    steps["to_model"] = lambda: to_model(terrain)
    times = {k: [] for k in steps}
    outs = {}
    for _ in range(args.repeat):
        for k, f in steps.items():
            t = time.perf_counter()
            outs[k] = f()
            times[k].append(time.perf_counter() - t)
    rounds = times
    med = {k: statistics.median(v) for k, v in times.items()}
    if mj:
        area_mj = cfg.size[0] * cfg.size[1] * cfg.num_rows * cfg.num_cols
        rows.append(("mjlab ROUGH_TERRAINS_CFG: generate + compile", med["mjlab"],
                     outs["mjlab"].ngeom, area_mj))
        spec = mujoco.MjSpec()
        gen(cfg).compile(spec)
        rates.append(("mjlab ROUGH_TERRAINS_CFG", step_rate(spec, args.steps)))
    for names in (False, True):
        label = "--mjcf-names (one named geom per solid)" if names else "default (merged)"
        m = outs[("load", names)]
        rows.append((f"terraingen MJCF {label}: from_xml_path", med[("load", names)], m.ngeom,
                     area))
        # per round: generate + write + load of that round, then the median over rounds
        total = statistics.median(sum(rounds[(k, names)][r] for k in ("generate", "write", "load"))
                                  for r in range(args.repeat))
        rows.append((f"  + generate ({med[('generate', names)]:.2f} s) + write "
                     f"({med[('write', names)]:.2f} s)", total, m.ngeom, area))
        rates.append((f"terraingen MJCF {label}",
                      step_rate(mujoco.MjSpec.from_file(paths[names]), args.steps)))
    rows.append(("terraingen.mujoco.to_model (MjSpec, no file)", med["to_model"],
                 outs["to_model"].ngeom, area))
    if mj:
        # the ratio round by round (each against mjlab's call of the same round)
        per_round = [sum(rounds[(k, False)][r] for k in ("generate", "write", "load"))
                     / rounds["mjlab"][r] for r in range(args.repeat)]
        print(f"generate + write + load ÷ mjlab, round by round: "
              f"{', '.join(f'{x:.2f}' for x in per_round)} (median "
              f"{statistics.median(per_round):.2f}, {sum(x < 1 for x in per_round)} of "
              f"{args.repeat} under 1)")
    base = rows[0][1] if mj else None
    print(f"MuJoCo {mujoco.__version__}, medians of {args.repeat} rounds (each round calls every row once, in turn)")
    print(f"| {'what':<62} | {'s':>6} | {'geoms':>6} | {'m²':>6} | {'÷ mjlab':>7} |")
    print(f"| {'-' * 62} | {'-' * 6} | {'-' * 6} | {'-' * 6} | {'-' * 7} |")
    for label, t, n, a in rows:
        ratio = f"{t / base:.2f}" if base else "n/a"
        print(f"| {label:<62} | {t:6.2f} | {n:6d} | {a:6.0f} | {ratio:>7} |")
    print()
    print(f"mj_step with 50 free boxes dropped on the terrain ({args.steps} steps; the merged file "
          "against --mjcf-names, today's geometry before merging, in the same run)")
    print(f"| {'model':<62} | {'steps/s':>8} | {'÷ names':>7} |")
    print(f"| {'-' * 62} | {'-' * 8} | {'-' * 7} |")
    ref = dict(rates).get("terraingen MJCF --mjcf-names (one named geom per solid)")
    for label, r in rates:
        print(f"| {label:<62} | {r:8.0f} | {r / ref:7.2f} |")
    if why:
        print(f"(no mjlab row: {why})")
    tmp.cleanup()


if __name__ == "__main__":
    main()
