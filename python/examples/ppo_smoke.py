"""PPO smoke run (stable-baselines3) on an easy course: learns, in about a CPU-minute, to
walk towards the goal under a high overhang (clearance 0.8 m, which any body height passes):
here mean progress 0.00 before, 1.00 (every evaluation episode a success) after 100 000 steps
in 49 s of training (8 single envs in a DummyVecEnv, torch on one thread).

Prints the mean progress (fraction of start -> goal covered, eval's measure) of the untrained
policy and of the trained one over the same evaluation episodes.

Run: ``python python/examples/ppo_smoke.py [--timesteps N]``.
"""

import argparse
import time

import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv

from terraingen.gym import ConfinedNavEnv

COURSE = [dict(kind="overhanging", value=0.8, background="flat", seed=0)]
CONFIG = dict(eval=dict(episode=dict(time_limit=10.0)))


def make(seed):
    return lambda: ConfinedNavEnv(courses=COURSE, seed=seed, observations=("proprio",), config=CONFIG)


def mean_progress(model, episodes=6):
    env = ConfinedNavEnv(courses=COURSE, seed=1000, observations=("proprio",), config=CONFIG)
    got = []
    obs, _ = env.reset(seed=1000)
    while len(got) < episodes:
        action, _ = model.predict(obs, deterministic=True)
        obs, _, terminated, truncated, info = env.step(action)
        if terminated or truncated:
            got.append(info["progress"])
            obs, _ = env.reset()
    return float(np.mean(got))


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--timesteps", type=int, default=100_000)
    args = p.parse_args()
    torch.set_num_threads(1)  # a small MLP: threads only contend
    venv = DummyVecEnv([make(s) for s in range(8)])
    model = PPO("MultiInputPolicy", venv, n_steps=256, batch_size=256, learning_rate=1e-3, seed=0, verbose=0)
    t = time.perf_counter()
    before = mean_progress(model)
    print(f"untrained: mean progress {before:.3f} ({time.perf_counter() - t:.1f} s)", flush=True)
    t = time.perf_counter()
    model.learn(total_timesteps=args.timesteps)
    took = time.perf_counter() - t
    after = mean_progress(model)
    print(f"mean progress before {before:.3f}, after {after:.3f} ({args.timesteps} steps in {took:.0f} s)")


if __name__ == "__main__":
    main()
