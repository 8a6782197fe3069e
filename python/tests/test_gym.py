"""The gymnasium environments (terraingen.gym): check_env passes, an eval cell replayed
through the Python env gives eval's outcomes, shapes and dtypes follow the observation
contract, outputs are deterministic, and bad actions are refused."""

import json

import numpy as np
import pytest

gymnasium = pytest.importorskip("gymnasium")

import terraingen  # noqa: E402
from terraingen.gym import OUTCOMES, ConfinedNavEnv, ConfinedNavVecEnv  # noqa: E402


def test_check_env_passes_on_the_single_env():
    from gymnasium.utils.env_checker import check_env

    env = ConfinedNavEnv(
        terrains=dict(seed=2, grid=(4, 3)),
        observations=("proprio", "rays", "height_scan"),
        config=dict(eval=dict(episode=dict(time_limit=0.5))),
    )
    check_env(env, skip_render_check=True)


def test_shapes_dtypes_and_spaces_follow_the_contract():
    env = ConfinedNavVecEnv(3, terrains=dict(seed=1, grid=(4, 3)), privileged=True)
    obs, info = env.reset(seed=4)
    shapes = {"voxels": (3, 32, 32, 32), "proprio": (3, 19), "rays": (3, 128), "height_scan": (3, 208)}
    assert set(obs) == set(shapes)
    for name, shape in shapes.items():
        assert obs[name].shape == shape and obs[name].dtype == np.float32, name
        assert env.single_observation_space[name].shape == shape[1:]
    assert obs in env.observation_space
    assert set(np.unique(obs["voxels"])) <= {0.0, 1.0}
    lo, hi = env.single_action_space.low, env.single_action_space.high
    assert env.single_action_space.shape == (6,)
    np.testing.assert_allclose(hi[:5], [1.0, 0.5, 1.0, 0.4, 0.4])
    np.testing.assert_allclose([lo[5], hi[5]], [0.25, 0.60])
    obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
    assert reward.shape == (3,) and reward.dtype == np.float32
    assert terminated.dtype == bool and truncated.dtype == bool
    assert info["teacher_action"].shape == (3, 6)
    assert info["privileged_rays"].shape == (3, 128)
    np.testing.assert_array_equal(info["privileged_rays"], obs["rays"])
    np.testing.assert_allclose(reward, info["reward_terms"].sum(axis=1), rtol=1e-6, atol=1e-6)


def run(env, steps, seed):
    rng = np.random.default_rng(0)
    out = []
    obs, _ = env.reset(seed=seed)
    out.append(obs)
    for _ in range(steps):
        a = rng.uniform(env.single_action_space.low, env.single_action_space.high, (env.num_envs, 6))
        out.append(env.step(a.astype(np.float32)))
    return out


def same(a, b):
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, (tuple, list)):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray):
        return a.dtype == b.dtype and a.tobytes() == b.tobytes()
    return a == b


def test_outputs_are_deterministic_and_change_with_the_seed():
    make = lambda: ConfinedNavVecEnv(  # noqa: E731
        2,
        terrains=dict(seed=1, grid=(4, 3), levels=3),
        observations=("voxels", "proprio"),
        config=dict(eval=dict(episode=dict(time_limit=0.3))),
    )
    a, b = run(make(), 40, seed=7), run(make(), 40, seed=7)
    assert same(a, b)
    c = run(make(), 40, seed=8)
    assert not same(a[0], c[0])


def test_bad_actions_are_refused_naming_the_env():
    env = ConfinedNavVecEnv(2, courses=[dict(kind="obstacle", value=0.2, background="flat", seed=0)])
    env.reset()
    a = np.zeros((2, 6), np.float32)
    a[1, 3] = np.nan
    with pytest.raises(terraingen.ConfigError, match="env 1"):
        env.step(a)
    with pytest.raises((terraingen.ConfigError, ValueError)):
        env.step(np.zeros((3, 6), np.float32))
    with pytest.raises(terraingen.TooLargeError):
        ConfinedNavVecEnv(10**9, terrains=dict(seed=1))
    with pytest.raises(terraingen.ConfigError):
        ConfinedNavVecEnv(1, rewards=dict(fall=-1.0))


def test_an_eval_cell_replayed_through_the_env_gives_evals_outcomes(cli, tmp_path):
    trials, seed = 2, 5
    cli(
        "eval", "--policy", "builtin:high", "--policy", "builtin:teacher", "--courses", "obstacle",
        "--trials", trials, "--seed", seed, "--out", tmp_path, cwd=tmp_path,
    )
    report = json.loads((tmp_path / "results.json").read_text())
    cells = {(c["course"], c["policy"]): c["episodes"] for c in report["cells"]}
    courses = 1 + max(c for c, _ in cells)
    for p, privileged in [(0, False), (1, True)]:
        env = ConfinedNavVecEnv(
            courses, courses="obstacle", seed=seed, observations=("proprio",), privileged=privileged
        )
        obs, info = env.reset()
        got = [[] for _ in range(courses)]
        robot = json.loads(env.native.config_json())["eval"]["robot"]
        high = np.array([robot["walk_speed"], 0, 0, 0, 0, robot["high_height"]], np.float32)
        while min(len(g) for g in got) < trials:
            a = info["teacher_action"] if privileged else np.tile(high, (courses, 1))
            obs, reward, terminated, truncated, info = env.step(a)
            for i in np.flatnonzero(terminated | truncated):
                got[i].append((OUTCOMES[info["outcome"][i]], float(info["time"][i])))
        for c in range(courses):
            want = [(e["outcome"], e["time"]) for e in cells[(c, p)][:trials]]
            assert [(o, pytest.approx(t, abs=1e-6)) for o, t in got[c][:trials]] == want, (c, p)


def test_a_robot_stuck_at_a_block_ends_its_episode_early_and_says_so():
    # walking straight into a 0.45 m obstacle (taller than any step) with the stuck rule at
    # 2 s: the episode ends blocked long before its 30 s limit, its result says stuck
    env = ConfinedNavVecEnv(
        1, courses=[dict(kind="obstacle", value=0.45, background="flat", seed=0)],
        observations=("proprio",), config=dict(eval=dict(episode=dict(stuck_time=2.0))),
    )
    env.reset(seed=0)
    forward = np.array([[1.0, 0.0, 0.0, 0.0, 0.0, 0.5]], dtype=np.float32)
    for step in range(3000):
        _, _, term, trunc, info = env.step(forward)
        if term[0] or trunc[0]:
            break
    result = env.last_results()[0]
    assert result is not None and result["stuck"] is True, result
    assert result["outcome"] == "blocked_by_step", result
    assert result["time"] < 15.0, result
    # without the rule the same walk runs to the time limit
    env = ConfinedNavVecEnv(
        1, courses=[dict(kind="obstacle", value=0.45, background="flat", seed=0)],
        observations=("proprio",), config=dict(eval=dict(episode=dict(stuck_time=0.0, time_limit=12.0))),
    )
    env.reset(seed=0)
    for step in range(3000):
        _, _, term, trunc, info = env.step(forward)
        if term[0] or trunc[0]:
            break
    result = env.last_results()[0]
    assert result["stuck"] is False and result["time"] >= 12.0 - 1e-3, result
