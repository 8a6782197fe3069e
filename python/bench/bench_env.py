"""Benchmark table of terraingen.gym.ConfinedNavVecEnv: env steps per second at 64 envs on
random training terrains (6 x 4 tiles with overhangs), with proprio + rays and with noisy
32^3 voxels + proprio, and the Python overhead per batched step: the wrapper's ``step``
(action conversion, copies of the observations, the ``info`` dict) against the native step
alone (the Rust work, GIL released) measured in the same run.

The actions are uniform random in the action space, so many episodes end early (falls) and
resets weigh more than in ``cargo bench --bench env`` (which walks forward); the default 1000
steps include them (the ``resets`` column: episodes that ended per 1000 env steps of the
wrapper's half). The wrapper's time per env step over that of the proprio-only env (about a
bare robot step) in the same run is the ``x proprio env step`` column. Run: ``python
python/bench/bench_env.py [--steps N] [--envs N]``. Goals (2 cores): >= 50 000
env steps/s with proprio + rays, >= 5 000 with voxels, Python overhead < 20 % at 64 envs.
"""

import argparse
import os
import time

import numpy as np

from terraingen.gym import ConfinedNavVecEnv


def measure(observations, envs, steps, episodes_per_terrain=1):
    terrains = dict(seed=1, episodes_per_terrain=episodes_per_terrain)
    env = ConfinedNavVecEnv(envs, terrains=terrains, observations=observations)
    env.reset(seed=1)
    rng = np.random.default_rng(0)
    lo, hi = env.single_action_space.low, env.single_action_space.high
    actions = [rng.uniform(lo, hi, (envs, 6)).astype(np.float32) for _ in range(16)]
    native = env.native
    # the native step alone (the Rust work) and the full wrapper step, interleaved so that
    # both see the same machine load
    t_native = t_full = 0.0
    ended = 0
    for s in range(steps):
        a = actions[s % 16]
        t = time.perf_counter()
        if s % 2 == 0:
            native.step(a)
            t_native += time.perf_counter() - t
        else:
            _, _, terminated, truncated, _ = env.step(a)
            t_full += time.perf_counter() - t
            ended += int(np.count_nonzero(terminated | truncated))
    half = steps // 2
    return envs * half / t_full, t_native / half, t_full / half, 1000 * ended / (envs * half)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=1000)
    p.add_argument("--envs", type=int, default=64)
    args = p.parse_args()
    print(f"{args.envs} envs, {args.steps} batched steps, {os.cpu_count()} cpus, load {os.getloadavg()[0]:.1f}")
    print()
    print("| observations | env steps/s | ms per batched step (wrapper) | ms native step | Python overhead | x proprio env step | resets |")
    print("| --- | ---: | ---: | ---: | ---: | ---: | ---: |")
    rows = [
        ("proprio", ("proprio",), 1),
        ("proprio + rays", ("proprio", "rays"), 1),
        ("proprio + rays, 8 episodes per terrain", ("proprio", "rays"), 8),
        ("noisy voxels 32^3 + proprio", ("voxels", "proprio"), 1),
    ]
    base = None
    for name, obs, k in rows:
        rate, native, full, resets = measure(obs, args.envs, args.steps, k)
        base = base or full
        print(f"| {name} | {rate:.0f} | {full * 1e3:.2f} | {native * 1e3:.2f} | {100 * (full - native) / full:.1f} % | {full / base:.2f} | {resets:.1f} |")


if __name__ == "__main__":
    main()
