"""DAgger distillation of the built-in privileged teacher into the voxel student.

Each iteration collects ``seq_len`` steps from ``num_envs`` environments of
:class:`terraingen.gym.ConfinedNavVecEnv` on random WFC training terrains with overhangs and
difficulty levels (never the benchmark courses), with the harness's default sensor noise on the
voxels. Every step the student acts (its recurrent state carried through the episode) and the
env executes, per env and step, the teacher's command with probability ``beta`` and the
student's otherwise (``beta`` falls linearly from ``beta_start`` to ``beta_end`` over the first
``beta_decay`` of the iterations: DAgger's mixture, so the student learns to recover from its own
mistakes). Each collected step is labelled with the teacher's command for that state and the
privileged ray scan. The sequences (voxels stored as bits) go into a replay ring; each iteration
then takes ``updates`` gradient steps on ``batch`` sequences from it, by truncated
backpropagation through time from the recurrent state stored at the sequence's start (the
first ``burn_in`` steps only warm the state up), with the loss

    action MSE (commands normalised to [-1, 1] over the robot's limits, each dimension weighted
    by ``action_weights``)
      + recon_weight * ray reconstruction MSE (distances / 3 m).

The training terrains have denser and lower overhangs than the generator's default (see
``TrainConfig.terrains``), so that crouching and tilting are common in the teacher's commands.
Every ``eval_every`` iterations the student is scored greedily (beta = 0, no teacher) on a
held-out procedural set (a master seed that training never uses, and the generator's default
overhangs: the benchmark procedural set's distribution), one episode per env.
"""

from __future__ import annotations

import csv
import json
import os
import platform
import subprocess
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Optional

import numpy as np
import torch

from ..gym import OUTCOMES, ConfinedNavVecEnv
from .student import RAY_RANGE, RAYS, SMOKE, PROPRIO, VOXELS, Student, StudentConfig, export_onnx

VOXEL_BYTES = VOXELS[0] * VOXELS[1] * VOXELS[2] // 8


@dataclass
class TrainConfig:
    """Every number of a training run (the defaults are the shipped student's run)."""

    seed: int = 0
    iterations: int = 1000
    num_envs: int = 64
    seq_len: int = 32
    burn_in: int = 8
    batch: int = 16
    updates: int = 2
    replay: int = 6000
    #: Each sampled sequence drops occupied voxels (on top of the sensor noise) with a
    #: probability drawn uniformly from these, for robustness to sparser sensors: 2^-k for
    #: k = 0 (none), 4, 3, 2, applied to the stored bits as the AND of k random bytes.
    dropout_aug: tuple = (0, 4, 3, 2)
    lr: float = 5e-4
    lr_end: float = 5e-5
    grad_clip: float = 1.0
    recon_weight: float = 0.2
    beta_start: float = 1.0
    beta_end: float = 0.0
    beta_decay: float = 0.3
    #: Weight of each command dimension (vx, vy, yaw rate, roll, pitch, body height) in the
    #: action loss: the posture dimensions matter most where they are used and are used on
    #: few steps, so they count twice.
    action_weights: tuple = (1.0, 1.0, 1.0, 2.0, 2.0, 2.0)
    #: Random training terrains (``ConfinedNavVecEnv``'s ``terrains=``), master seed = ``seed``.
    #: Overhangs ten times as dense as the generator's default and lower (clearance 0.3 to
    #: 0.65 m at the top level): with the default ones (about one per 10 x 6 m terrain, most
    #: higher than the standing robot) the teacher walks around them and crouches (body height
    #: below 0.45 m) on under 1 % of steps, and a student trained there never learns to; on
    #: these, on about 13 %. (3 m corridors with clearance 0.3 to 0.5 m and body height weighted
    #: four times, tried too, did no better on the paper's grids and worse on the procedural set.)
    terrains: dict = field(default_factory=lambda: dict(
        grid=(10, 6), tile_size=1.0, levels=10,
        overhangs=dict(density=20.0, clearance=(0.3, 0.65)),
    ))
    #: Terrains of the held-out procedural set: the generator's default overhangs, the
    #: distribution of the benchmark's procedural set, not the training one.
    eval_terrains: dict = field(default_factory=lambda: dict(grid=(10, 6), tile_size=1.0, levels=10))
    #: The env's stuck rule (``episode.stuck_time``, seconds; 0: off). Off, as in the shipped
    #: run (made before the harness turned it on by default): an episode where the student is
    #: stuck keeps collecting the teacher's labels for how to get away.
    stuck_time: float = 0.0
    eval_every: int = 200
    eval_envs: int = 32
    #: Master seed of the held-out procedural set (training terrains use ``seed``).
    eval_seed: int = 777_777
    checkpoint_every: int = 200
    #: Torch threads. The env steps on every core (rayon) between the network's calls; on a
    #: shared machine one torch thread is several times faster than two (no waiting for a
    #: descheduled peer in every operator).
    threads: int = 1
    student: StudentConfig = field(default_factory=StudentConfig)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["student"] = self.student.to_dict()
        for key in ("terrains", "eval_terrains"):
            d[key] = json.loads(json.dumps(getattr(self, key)))
        return d


def smoke_config() -> TrainConfig:
    """A run of seconds with a tiny network: the same code path, for CI."""
    return TrainConfig(
        iterations=6, num_envs=4, seq_len=12, burn_in=2, batch=4, updates=1, replay=64,
        eval_every=3, eval_envs=2, checkpoint_every=3, student=SMOKE,
        terrains=dict(grid=(4, 3), tile_size=1.0, levels=3, overhangs=dict(density=20.0)),
        eval_terrains=dict(grid=(4, 3), tile_size=1.0, levels=3),
    )


class Replay:
    """A ring of sequences: voxels as bits, proprio, first flags, teacher commands, rays, and
    the recurrent state at each sequence's start."""

    def __init__(self, capacity: int, seq_len: int, layers: int, hidden: int):
        self.capacity, self.size, self.next = capacity, 0, 0
        self.vox = np.zeros((capacity, seq_len, VOXEL_BYTES), np.uint8)
        self.proprio = np.zeros((capacity, seq_len, PROPRIO), np.float32)
        self.first = np.zeros((capacity, seq_len), np.float32)
        self.teacher = np.zeros((capacity, seq_len, 6), np.float32)
        self.rays = np.zeros((capacity, seq_len, RAYS), np.float32)
        self.h0 = np.zeros((capacity, layers, hidden), np.float32)

    def add(self, vox, proprio, first, teacher, rays, h0):
        """Adds a batch of N sequences ([T, N, ...] arrays as collected; h0 [layers, N, hidden])."""
        n = proprio.shape[1]
        idx = (self.next + np.arange(n)) % self.capacity
        self.vox[idx] = vox.swapaxes(0, 1)
        self.proprio[idx] = proprio.swapaxes(0, 1)
        self.first[idx] = first.swapaxes(0, 1)
        self.teacher[idx] = teacher.swapaxes(0, 1)
        self.rays[idx] = rays.swapaxes(0, 1)
        self.h0[idx] = h0.swapaxes(0, 1)
        self.next = (self.next + n) % self.capacity
        self.size = min(self.size + n, self.capacity)

    def sample(self, rng: np.random.Generator, b: int, dropout=(0,)):
        """b sequences as torch tensors (voxels unpacked to float32 0/1), each with its
        occupied voxels dropped with probability 2^-k, k drawn from ``dropout`` (0: none)."""
        idx = np.sort(rng.choice(self.size, size=min(b, self.size), replace=False))
        bits = self.vox[idx]
        for row, k in zip(bits, rng.choice(np.asarray(dropout), size=len(idx))):
            if k > 0:
                drop = rng.integers(0, 256, size=row.shape, dtype=np.uint8)
                for _ in range(int(k) - 1):
                    drop &= rng.integers(0, 256, size=row.shape, dtype=np.uint8)
                row &= ~drop
        vox = np.unpackbits(bits, axis=-1).reshape(len(idx), -1, *VOXELS)
        t = torch.from_numpy
        return (
            t(vox).float(), t(self.proprio[idx]), t(self.first[idx]), t(self.teacher[idx]),
            t(self.rays[idx]), t(self.h0[idx]).transpose(0, 1).contiguous(),
        )


def _env(cfg: TrainConfig, terrains: dict, n: int, seed: int,
         privileged: bool) -> ConfinedNavVecEnv:
    terrains = dict(terrains, seed=seed)
    return ConfinedNavVecEnv(
        n, terrains=terrains, observations=("voxels", "proprio"), privileged=privileged,
        seed=seed, copy=False, config=dict(eval=dict(episode=dict(stuck_time=cfg.stuck_time))),
    )


def _pack(voxels: np.ndarray) -> np.ndarray:
    """[N, X, Y, Z] float 0/1 -> [N, X*Y*Z/8] bits."""
    return np.packbits(voxels.reshape(voxels.shape[0], -1) > 0.5, axis=-1)


def evaluate(student: Optional[Student], cfg: TrainConfig, use_teacher: bool = False) -> dict:
    """One episode per env on the held-out procedural set, greedy: the student (or, with
    ``use_teacher``, the built-in teacher through the same env). Returns the outcome counts,
    the success rate and the mean progress."""
    env = _env(cfg, cfg.eval_terrains, cfg.eval_envs, cfg.eval_seed, privileged=use_teacher)
    obs, info = env.reset(seed=cfg.eval_seed)
    n = env.num_envs
    done = np.zeros(n, bool)
    outcome = np.full(n, -1)
    progress = np.zeros(n)
    h = student.initial_state(n) if student is not None else None
    with torch.no_grad():
        while not done.all():
            if use_teacher:
                a = info["teacher_action"]
            else:
                cmd, h = student.step(
                    torch.from_numpy(obs["voxels"]).unsqueeze(1), torch.from_numpy(obs["proprio"]), h
                )
                a = cmd.numpy()
            obs, _, term, trunc, info = env.step(a)
            ended = (term | trunc) & ~done
            outcome[ended] = info["outcome"][ended]
            progress[ended] = info["progress"][ended]
            done |= ended
            if h is not None:
                h = h * torch.from_numpy(~(term | trunc)).float().view(1, n, 1)
    counts = {name: int((outcome == k).sum()) for k, name in enumerate(OUTCOMES)}
    return dict(episodes=n, success=float((outcome == 0).mean()), progress=float(progress.mean()), outcomes=counts)


def atomic(path: Path, write) -> None:
    """Calls ``write(tmp)`` on a temporary file beside ``path``, then renames it onto ``path``:
    an interrupted run leaves the previous file (or none), never a truncated one."""
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()


def git_revision() -> str:
    """The repository's HEAD (with ``-dirty`` if the tree has changes), or "unknown"."""
    here = Path(__file__).resolve().parent
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain"], cwd=here, capture_output=True, text=True, check=True).stdout.strip()
        return rev + ("-dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def train(cfg: TrainConfig, out: Path, progress: bool = True, resume: bool = False) -> dict:
    """Trains a student by DAgger (module docs) into ``out``: ``student.pt`` (weights and
    configs), ``student.onnx``, ``train_log.csv``, ``checkpoints/``, ``training.json``. Returns
    the training summary (also in ``training.json``)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "checkpoints").mkdir(exist_ok=True)
    torch.set_num_threads(cfg.threads)
    torch.manual_seed(cfg.seed)
    rng = np.random.default_rng(cfg.seed)
    env = _env(cfg, cfg.terrains, cfg.num_envs, cfg.seed, privileged=True)
    lo, hi = env.single_action_space.low, env.single_action_space.high
    student = Student(cfg.student, lo, hi)
    opt = torch.optim.Adam(student.parameters(), lr=cfg.lr)
    weights = torch.tensor(cfg.action_weights, dtype=torch.float32)
    sched = torch.optim.lr_scheduler.LambdaLR(
        opt, lambda i: (cfg.lr_end / cfg.lr) ** min(1.0, i / max(1, cfg.iterations))
    )
    replay = Replay(cfg.replay, cfg.seq_len, cfg.student.layers, cfg.student.hidden)
    n, T = env.num_envs, cfg.seq_len
    start_it, env_steps, wall0, elapsed0 = 0, 0, time.time(), 0.0
    log_path = out / "train_log.csv"
    columns = ["iteration", "env_steps", "wall_s", "beta", "lr", "loss_action", "loss_recon",
               "episodes", "rollout_success", "eval_success", "eval_progress"]
    obs, info = env.reset(seed=cfg.seed)
    ckpt = out / "checkpoints" / "last.pt"
    if resume and ckpt.exists():
        state = torch.load(ckpt, weights_only=False)
        student.load_state_dict(state["student"])
        opt.load_state_dict(state["opt"])
        sched.load_state_dict(state["sched"])
        start_it, env_steps, elapsed0 = state["iteration"], state["env_steps"], state["wall_s"]
        rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        # the env restarts its episode stream from a seed derived from the iteration: a resumed
        # run is reproducible, though not the same as an uninterrupted one
        obs, info = env.reset(seed=cfg.seed + 1_000_003 * start_it)
    else:
        with open(log_path, "w", newline="") as f:
            csv.writer(f).writerow(columns)
    first = np.ones(n, bool)
    h = student.initial_state(n)
    bar = None
    if progress:
        try:
            from tqdm import tqdm

            bar = tqdm(total=cfg.iterations, initial=start_it, desc="DAgger", unit="it")
        except ImportError:
            bar = None
    evals = []
    bufs = dict(
        vox=np.zeros((T, n, VOXEL_BYTES), np.uint8), proprio=np.zeros((T, n, PROPRIO), np.float32),
        first=np.zeros((T, n), np.float32), teacher=np.zeros((T, n, 6), np.float32),
        rays=np.zeros((T, n, RAYS), np.float32),
    )
    for it in range(start_it, cfg.iterations):
        frac = it / max(1, cfg.iterations * cfg.beta_decay)
        beta = cfg.beta_start + (cfg.beta_end - cfg.beta_start) * min(1.0, frac)
        h0 = h.numpy().copy()
        ended_n = success_n = 0
        student.eval()
        with torch.no_grad():
            for t in range(T):
                bufs["vox"][t] = _pack(obs["voxels"])
                bufs["proprio"][t] = obs["proprio"]
                bufs["first"][t] = first
                bufs["teacher"][t] = info["teacher_action"]
                bufs["rays"][t] = info["privileged_rays"]
                h = h * torch.from_numpy(~first).float().view(1, n, 1)
                a, h = student.step(
                    torch.from_numpy(obs["voxels"]).unsqueeze(1), torch.from_numpy(obs["proprio"]), h
                )
                a = a.numpy()
                use_teacher = rng.random(n) < beta
                a[use_teacher] = info["teacher_action"][use_teacher]
                obs, _, term, trunc, info = env.step(a)
                first = term | trunc
                ended_n += int(first.sum())
                success_n += int(info["success"].sum())
        env_steps += n * T
        replay.add(bufs["vox"], bufs["proprio"], bufs["first"], bufs["teacher"], bufs["rays"], h0)
        student.train()
        la = lr_ = 0.0
        for _ in range(cfg.updates):
            vox, prop, fst, teach, rays, hs = replay.sample(rng, cfg.batch, cfg.dropout_aug)
            cmd, recon, _ = student(vox, prop, fst, hs)
            k = cfg.burn_in
            err = (cmd[:, k:] - student.normalise_action(teach[:, k:])) ** 2
            loss_a = (err * weights).sum(-1).mean() / weights.sum()
            loss_r = ((recon[:, k:] - rays[:, k:] / RAY_RANGE) ** 2).mean()
            loss = loss_a + cfg.recon_weight * loss_r
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(student.parameters(), cfg.grad_clip)
            opt.step()
            la += loss_a.item() / cfg.updates
            lr_ += loss_r.item() / cfg.updates
        sched.step()
        row = dict(iteration=it + 1, env_steps=env_steps, wall_s=round(elapsed0 + time.time() - wall0, 1),
                   beta=round(beta, 4), lr=opt.param_groups[0]["lr"], loss_action=la, loss_recon=lr_,
                   episodes=ended_n, rollout_success=success_n / ended_n if ended_n else "",
                   eval_success="", eval_progress="")
        last = it + 1 == cfg.iterations
        if (it + 1) % cfg.eval_every == 0 or last:
            student.eval()
            e = evaluate(student, cfg)
            evals.append(dict(iteration=it + 1, **e))
            row["eval_success"], row["eval_progress"] = e["success"], e["progress"]
        with open(log_path, "a", newline="") as f:
            csv.writer(f).writerow([row[c] for c in columns])
        if (it + 1) % cfg.checkpoint_every == 0 or last:
            state = dict(student=student.state_dict(), opt=opt.state_dict(), sched=sched.state_dict(),
                         iteration=it + 1, env_steps=env_steps, wall_s=row["wall_s"],
                         rng=rng.bit_generator.state, torch_rng=torch.get_rng_state(),
                         config=cfg.to_dict())
            atomic(out / "checkpoints" / f"it{it + 1:05d}.pt", lambda p: torch.save(state, p))
            atomic(ckpt, lambda p: torch.save(state, p))
        if bar is not None:
            bar.set_postfix(loss=f"{la:.4f}", beta=f"{beta:.2f}", ev=row["eval_success"])
            bar.update(1)
    if bar is not None:
        bar.close()
    student.eval()
    weights = dict(student=student.state_dict(), config=cfg.to_dict())
    atomic(out / "student.pt", lambda p: torch.save(weights, p))
    atomic(out / "student.onnx", lambda p: export_onnx(student, p))
    teacher_eval = evaluate(None, cfg, use_teacher=True)
    summary = dict(
        config=cfg.to_dict(), env_steps=env_steps, wall_s=round(elapsed0 + time.time() - wall0, 1),
        git_revision=git_revision(), torch=torch.__version__, python=platform.python_version(),
        machine=f"{platform.machine()}, {os.cpu_count()} cores", evals=evals,
        heldout_teacher=teacher_eval, parameters=sum(p.numel() for p in student.parameters()),
    )
    atomic(out / "training.json", lambda p: p.write_text(json.dumps(summary, indent=2) + "\n"))
    return summary


def load(path) -> Student:
    """A trained student from a ``student.pt`` written by :func:`train`."""
    state = torch.load(path, weights_only=False)
    cfg = StudentConfig.from_dict(state["config"]["student"])
    s = Student(cfg, torch.zeros(6), torch.ones(6))
    s.load_state_dict(state["student"])
    return s.eval()
