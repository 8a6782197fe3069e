"""Gymnasium environments of terraingen's evaluation model, stepped in Rust.

``ConfinedNavVecEnv`` is a ``gymnasium.vector.VectorEnv`` of N robots (the reduced-order
quadruped of the README's "The evaluation model") walking from a start to a goal on benchmark
courses or random training terrains with overhangs; ``ConfinedNavEnv`` is one of them as a
``gymnasium.Env``. The batched step runs in Rust (``terraingen._native.VecEnv``) in parallel
on all cores, with the GIL released, writing into numpy buffers allocated once.

- **Observations**: a ``Dict`` space with any of ``voxels`` (32 x 32 x 32 float32 0/1, index
  ``[x, y, z]``), ``proprio`` (19), ``rays`` (128, m), ``height_scan`` (208, m): the names,
  shapes and layout of the README's "Observations" contract (what an ONNX policy reads).
- **Actions**: the 6D command (vx, vy, yaw rate, roll, pitch, body height) as a float32 ``Box``
  with the robot's limits; the robot clamps out-of-range values as ``eval`` does; a non-finite
  value raises ``terraingen.ConfigError`` naming the env.
- **Autoreset**: ``AutoresetMode.SAME_STEP``. In the step an episode ends, ``obs`` already
  holds the next episode's first observation, and ``info["final_obs"]`` (a dict by name,
  masked by ``info["_final_obs"]``) the ended episode's last one.
- **Episodes end** by ``terminated`` (success or fall) or ``truncated`` (the time limit);
  ``info`` holds per env bool arrays ``success``, ``fell``, ``blocked_by_step``,
  ``blocked_by_ceiling``, ``timeout`` (True in the step an episode ended that way; eval's
  classification), ``outcome`` (int8 code into ``OUTCOMES``, -1 while running), ``progress``
  (fraction of start -> goal covered) and ``time`` (s), and ``reward_terms`` (N x 6, columns
  ``REWARD_TERMS``). With ``privileged=True`` also ``teacher_action`` (N x 6, the built-in
  teacher's command for the current step; its plan costs ~85 ms per episode) and
  ``privileged_rays`` (N x 128, the ray scan).
- **Terrains**: ``courses=`` "all", "paper", a kind name or list of kind names (what
  ``terraingen eval --courses`` runs) or a list of course-spec dicts; env episodes are then
  eval's episodes (same trials, seeds and noise; ``seed`` is eval's ``--seed``), so an eval
  cell replays exactly. Otherwise random training terrains (``terrains=dict(seed=, grid=,
  tile_size=, levels=, level=, episodes_per_terrain=, overhangs=)``), a new one per episode,
  or with ``episodes_per_terrain=K`` above 1 one per K episodes in a row (the later ones walk
  between other spawn and goal sites of the same terrain; fewer resets, less terrain variety);
  ``overhangs=dict(...)`` (the crate's ``OverhangConfig``, e.g. ``density``, ``clearance``)
  draws the terrains' overhangs denser or lower than the generator's default.
- **Rewards**: ``rewards=dict(progress=, success=, fall=, block=, collision=, smoothness=)``
  (the crate's ``RewardConfig``; each term off at weight 0; see the README's "Training
  environment").
"""

from __future__ import annotations

import json
from typing import Any, Iterable, Optional, Sequence, Union

import gymnasium
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from ._native import VecEnv as _NativeVecEnv

__all__ = ["ConfinedNavVecEnv", "ConfinedNavEnv", "OUTCOMES", "REWARD_TERMS", "OBSERVATIONS"]

#: Every observation name, in the contract's order.
OBSERVATIONS = ("voxels", "proprio", "rays", "height_scan")
#: Outcome names by code (``info["outcome"]``).
OUTCOMES = ("success", "fell", "blocked_by_step", "blocked_by_ceiling", "timeout")
#: Reward term names (columns of ``info["reward_terms"]``).
REWARD_TERMS = ("progress", "success", "fall", "block", "collision", "smoothness")

_HIGH = {"voxels": 1.0, "proprio": np.inf, "rays": np.inf, "height_scan": np.inf}
_LOW = {"voxels": 0.0, "proprio": -np.inf, "rays": 0.0, "height_scan": 0.0}


def _native(
    num_envs: int,
    courses,
    terrains: Optional[dict],
    observations: Sequence[str],
    noise,
    rewards: Optional[dict],
    privileged: bool,
    seed: Optional[int],
    config: Optional[dict],
    background: str,
    course_seed: int,
) -> _NativeVecEnv:
    observations = tuple(observations)
    for name in observations:
        if name not in OBSERVATIONS:
            raise ValueError(f"unknown observation {name!r}: one of {OBSERVATIONS}")
    cfg: dict[str, Any] = dict(config or {})
    cfg["observe"] = list(observations)
    cfg["teacher"] = bool(privileged)
    cfg["privileged_rays"] = bool(privileged)
    if rewards is not None:
        cfg["rewards"] = dict(rewards)
    if noise is not None:
        ev = cfg.setdefault("eval", {})
        obs = ev.setdefault("observations", {})
        if noise is False or noise == "none":
            noise = dict(offset=[0, 0, 0], jitter=[0, 0, 0], dropout=0.0, flip=0.0, occlusion=False)
        obs["noise"] = dict(noise)
    kwargs: dict[str, Any] = dict(config=json.dumps(cfg), background=background, course_seed=course_seed)
    if seed is not None:
        kwargs["seed"] = int(seed)
    if courses is not None:
        if terrains is not None:
            raise ValueError("give courses or terrains, not both")
        if isinstance(courses, str):
            kwargs["courses_name"] = courses
        else:
            courses = list(courses)
            if all(isinstance(c, str) for c in courses):
                kwargs["courses_name"] = ",".join(courses)
            else:
                kwargs["courses"] = json.dumps(courses)
    elif terrains is not None:
        t = dict(terrains)
        if "grid" in t:
            t["grid"] = list(t["grid"])
        kwargs["training"] = json.dumps(t)
    return _NativeVecEnv(int(num_envs), **kwargs)


def _obs_space(native: _NativeVecEnv, buffers: dict) -> spaces.Dict:
    parts = {}
    for name in native.observations:
        shape = buffers["obs"][name].shape[1:]
        parts[name] = spaces.Box(_LOW[name], _HIGH[name], shape=shape, dtype=np.float32)
    return spaces.Dict(parts)


class ConfinedNavVecEnv(VectorEnv):
    """N robots navigating confined terrains, stepped in Rust (module docs).

    Args:
        num_envs: number of environments (1 to 4096).
        courses: None, "all", "paper", a kind name or list of kind names, or a list of
            course-spec dicts (``dict(kind="obstacle", value=0.2, background="flat", seed=0)``).
        terrains: None or ``dict(seed=, grid=(w, h), tile_size=, levels=, level=,
            episodes_per_terrain=)`` for random training terrains (the default when
            ``courses`` is None); ``episodes_per_terrain`` (default 1) is how many episodes in
            a row one terrain serves; ``overhangs`` (a dict of the crate's ``OverhangConfig``;
            default the generator's) how their overhangs are drawn at full difficulty.
        observations: which of ``OBSERVATIONS`` to return.
        noise: None (the default depth-sensor noise on the voxels), False / "none" (exact), or
            a dict of the noise model's fields (``offset``, ``jitter``, ``dropout``, ``flip``,
            ``occlusion``).
        rewards: None or a dict of reward weights (``REWARD_TERMS``).
        privileged: also return ``teacher_action`` and ``privileged_rays`` in ``info``.
        seed: eval's seed for courses, the terrains' master seed for training terrains.
        config: a dict of the crate's ``EnvConfig`` (``eval``: robot, observations, episode,
            courses params), applied under the arguments above.
        background: "flat" or "rough" for courses given by name.
        course_seed: the rough background's seed for courses given by name.
        copy: return copies of the observation buffers (False: the buffers themselves, which
            the next step overwrites).
    """

    metadata = {"autoreset_mode": AutoresetMode.SAME_STEP}

    def __init__(
        self,
        num_envs: int,
        courses: Union[None, str, Iterable] = None,
        terrains: Optional[dict] = None,
        observations: Sequence[str] = OBSERVATIONS,
        noise=None,
        rewards: Optional[dict] = None,
        privileged: bool = False,
        seed: Optional[int] = None,
        config: Optional[dict] = None,
        background: str = "flat",
        course_seed: int = 0,
        copy: bool = True,
    ):
        self._env = _native(
            num_envs, courses, terrains, observations, noise, rewards, privileged, seed, config,
            background, course_seed,
        )
        self._buf = self._env.buffers()
        self.num_envs = self._env.num_envs
        self.privileged = bool(privileged)
        self.copy = copy
        lo, hi = self._env.action_bounds()
        self.single_action_space = spaces.Box(
            np.array(lo, dtype=np.float32), np.array(hi, dtype=np.float32), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.single_observation_space = _obs_space(self._env, self._buf)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._actions = np.zeros((self.num_envs, 6), dtype=np.float32)
        self._names = tuple(self._env.observations)

    @property
    def native(self) -> _NativeVecEnv:
        """The native ``terraingen._native.VecEnv`` (its buffers, results and origins)."""
        return self._env

    def _obs(self, which: str = "obs") -> dict:
        src = self._buf[which]
        if self.copy:
            return {n: src[n].copy() for n in self._names}
        return {n: src[n] for n in self._names}

    def _info(self) -> dict:
        b = self._buf
        outcome = b["outcome"].copy()
        info: dict[str, Any] = {
            "outcome": outcome,
            "progress": b["progress"].copy(),
            "time": b["time"].copy(),
            "reward_terms": b["terms"].copy(),
        }
        for code, name in enumerate(OUTCOMES):
            info[name] = outcome == code
        if self.privileged:
            info["teacher_action"] = b["teacher"].copy()
            info["privileged_rays"] = b["privileged_rays"].copy()
        ended = outcome >= 0
        if ended.any():
            info["final_obs"] = {n: b["final_obs"][n].copy() for n in self._names}
            info["_final_obs"] = ended
        return info

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts every env's next episode (``seed``: restart the episode sequence under it).

        Returns ``(obs, info)``."""
        if seed is not None and not isinstance(seed, (int, np.integer)):
            seed = int(seed[0])  # gymnasium passes a list of seeds per env; the first is the master
        self._env.reset(None if seed is None else int(seed))
        return self._obs(), self._info()

    def step(self, actions):
        """Steps every env with its 6D command; returns ``(obs, reward, terminated, truncated,
        info)`` (module docs for the autoreset and ``info``)."""
        a = np.asarray(actions, dtype=np.float32)
        if a.shape != (self.num_envs, 6):
            a = a.reshape(self.num_envs, 6)
        np.copyto(self._actions, a)
        self._env.step(self._actions)
        b = self._buf
        return (
            self._obs(),
            b["reward"].copy(),
            b["terminated"].copy(),
            b["truncated"].copy(),
            self._info(),
        )

    def last_results(self) -> list:
        """Each env's last finished episode (eval's result: outcome, time, progress, contact
        counts, whether the stuck rule ended it, final position, mean commands) as a dict, or None."""
        return self._env.last_results()

    def close_extras(self, **kwargs):
        """Nothing to release (the native env is freed with the object)."""


class ConfinedNavEnv(gymnasium.Env):
    """One robot of ``ConfinedNavVecEnv`` as a ``gymnasium.Env`` (no autoreset: after an
    episode ends, call ``reset``). Takes the arguments of ``ConfinedNavVecEnv`` but
    ``num_envs``; ``info`` holds that env's scalars (``outcome`` as a name or None,
    ``progress``, ``time``, ``reward_terms``, and ``teacher_action`` / ``privileged_rays`` when
    privileged)."""

    metadata = {"render_modes": []}

    def __init__(self, **kwargs):
        kwargs.setdefault("copy", True)
        self._vec = ConfinedNavVecEnv(1, **kwargs)
        self.action_space = self._vec.single_action_space
        self.observation_space = self._vec.single_observation_space
        self._pending = None  # the next episode's first observation after an end

    def _one(self, info: dict) -> dict:
        code = int(info["outcome"][0])
        out = {
            "outcome": OUTCOMES[code] if code >= 0 else None,
            "progress": float(info["progress"][0]),
            "time": float(info["time"][0]),
            "reward_terms": info["reward_terms"][0],
        }
        if "teacher_action" in info:
            out["teacher_action"] = info["teacher_action"][0]
            out["privileged_rays"] = info["privileged_rays"][0]
        return out

    def reset(self, *, seed: Optional[int] = None, options: Optional[dict] = None):
        """Starts an episode (``seed``: restart the episode sequence under it)."""
        super().reset(seed=seed)
        if seed is None and self._pending is not None:
            obs, info = self._pending
            self._pending = None
            return obs, info
        self._pending = None
        obs, info = self._vec.reset(seed=seed)
        return {k: v[0] for k, v in obs.items()}, self._one(info)

    def step(self, action):
        """One step; on the step an episode ends, the observation is its last one."""
        obs, reward, terminated, truncated, info = self._vec.step(np.asarray(action, np.float32)[None])
        one = self._one(info)
        first = {k: v[0] for k, v in obs.items()}
        if terminated[0] or truncated[0]:
            self._pending = (first, {**one, "outcome": None, "progress": 0.0, "time": 0.0})
            first = {k: v[0] for k, v in info["final_obs"].items()}
        return first, float(reward[0]), bool(terminated[0]), bool(truncated[0]), one
