"""The native vector env and its SB3 adapter: equivalence with single envs, autoreset, info."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO, SAC
from stable_baselines3.common.env_util import make_vec_env
from stable_baselines3.common.vec_env import VecEnv

import ship_course_env  # noqa: F401  (registers the env)
from ship_course_env.vector_env import ShipCourseVectorEnv
from shipcourse.training.env import ShipCourseSB3VecEnv, make_sb3_vec_env

# Short horizons so that episodes end (truncation) inside a test; large actions on the paper
# plant crash it (termination). Both kinds of end go through the autoreset.
CASES = [
    ("paper-random", {"horizon": 0.03}, 1.0),
    ("frigate-waves-random", {"horizon": 2.0}, 1.0),
    ("mariner-slowdown-random", {"horizon": 1.5}, 1.0),
    ("frigate-turns", {"horizon": 3.0, "action_mode": "rate", "model_error": 0.2}, 1.0),
]


def _single_rollout(scenario, overrides, seed, actions):
    """What a NEXT_STEP vector env must return for one env, built from a single env."""
    env = gym.make("ShipCourse-v0", scenario=scenario, **overrides)
    obs, info = env.reset(seed=seed)
    out = [(obs, 0.0, False, False, info)]
    done = False
    for a in actions:
        if done:
            obs, info = env.reset()
            out.append((obs, 0.0, False, False, info))
            done = False
            continue
        obs, r, term, trunc, info = env.step(a)
        out.append((obs, r, term, trunc, info))
        done = term or trunc
    return out


@pytest.mark.parametrize("scenario, overrides, scale", CASES)
def test_vector_env_matches_single_envs(scenario, overrides, scale):
    n, seed, steps = 3, 11, 45
    rng = np.random.default_rng(5)
    actions = (scale * rng.uniform(-1, 1, size=(steps, n, 1))).astype(np.float32)
    venv = gym.make_vec("ShipCourse-v0", num_envs=n, scenario=scenario, **overrides)
    assert isinstance(venv, ShipCourseVectorEnv)
    obs, info = venv.reset(seed=seed)
    vec = [(obs, np.zeros(n), np.zeros(n, bool), np.zeros(n, bool), info)]
    for a in actions:
        vec.append(venv.step(a))
    ends = 0
    for i in range(n):
        single = _single_rollout(scenario, overrides, seed + i, actions[:, i])
        for k, (s, v) in enumerate(zip(single, vec)):
            s_obs, s_r, s_term, s_trunc, s_info = s
            v_obs, v_r, v_term, v_trunc, v_info = v
            # Bit-identical (documented): the same compiled kernel steps both.
            np.testing.assert_array_equal(v_obs[i], s_obs, err_msg=f"step {k}")
            assert v_r[i] == s_r, f"step {k}"
            assert (bool(v_term[i]), bool(v_trunc[i])) == (s_term, s_trunc), f"step {k}"
            ends += s_term or s_trunc
            reported = {key for key in v_info if not key.startswith("_") and v_info["_" + key][i]}
            assert reported == set(s_info), f"step {k}"
            for key, value in s_info.items():
                assert v_info[key][i] == value, (k, key)
    assert ends > 0  # the comparison went through at least one autoreset


def test_autoreset_next_step_semantics():
    n = 2
    venv = gym.make_vec("ShipCourse-v0", num_envs=n)  # paper case
    venv.reset(seed=0)
    # Env 0 at full rudder crashes within 0.1 s; env 1 with zero rudder keeps going.
    actions = np.array([[1.0], [0.0]], np.float32)
    for _ in range(200):
        obs, rew, term, trunc, info = venv.step(actions)
        if term[0]:
            break
    assert term[0] and not trunc[0] and not term[1]
    assert info["crashed"][0] and info["_crash_time"][0] and not info["_crash_time"][1]
    assert rew[0] == 0.0 and 0.0 < info["crash_time"][0] < 0.1
    steps_before = info["step"][1]
    obs, rew, term, trunc, info = venv.step(actions)
    # Env 0 was reset (its action ignored): reset observation, reward 0, flags False.
    assert rew[0] == 0.0 and not term[0] and not trunc[0]
    assert info["step"][0] == 0 and info["t"][0] == 0.0 and not info["crashed"][0]
    assert info["rudder"][0] == 0.0 and "crash_time" not in info
    single = gym.make("ShipCourse-v0")
    single.reset(seed=0)
    for _ in range(steps_before):
        single.step(np.array([1.0], np.float32))
    expected_obs, _ = single.reset()  # the same generator, continued
    np.testing.assert_array_equal(obs[0], expected_obs)
    # Env 1 was stepped normally.
    assert info["step"][1] == steps_before + 1
    obs, rew, term, trunc, info = venv.step(np.zeros((n, 1), np.float32))
    assert info["step"][0] == 1 and rew[0] > 0.0 and not term[0]


def test_truncation_at_horizon_then_reset():
    venv = gym.make_vec("ShipCourse-v0", num_envs=2, scenario="frigate-turns", horizon=1.0)
    venv.reset(seed=0)
    zeros = np.zeros((2, 1), np.float32)
    for _ in range(9):
        _, _, term, trunc, _ = venv.step(zeros)
        assert not term.any() and not trunc.any()
    _, _, term, trunc, info = venv.step(zeros)
    assert trunc.all() and not term.any() and np.all(info["t"] == pytest.approx(1.0))
    _, rew, term, trunc, info = venv.step(zeros)
    assert np.all(rew == 0.0) and np.all(info["step"] == 0) and not (term | trunc).any()


def test_info_arrays_have_single_env_keys_types_and_masks():
    n = 4
    venv = gym.make_vec("ShipCourse-v0", num_envs=n, scenario="frigate-waves")
    single = gym.make("ShipCourse-v0", scenario="frigate-waves")
    _, s_info = single.reset(seed=0)
    _, s_info = single.step(np.zeros(1, np.float32))[::4]
    for info in (venv.reset(seed=0)[1], venv.step(np.zeros((n, 1), np.float32))[4]):
        keys = [k for k in info if not k.startswith("_")]
        assert keys == list(s_info)  # same keys, same order
        for key in keys:
            assert info[key].shape == (n,)
            assert info["_" + key].dtype == np.bool_ and info["_" + key].all()
            assert np.all(np.isfinite(info[key]))
        assert info["crashed"].dtype == np.bool_
        assert np.issubdtype(info["step"].dtype, np.integer)
        assert info["t"].dtype == np.float64


def test_per_env_seeds_and_randomized_scenarios():
    venv = ShipCourseVectorEnv(num_envs=3, scenario="paper-random")
    venv.reset(seed=42)
    levels = [sc.phi0_schedule.level for sc in venv.episode_scenarios]
    assert len(set(levels)) == 3 and all(800 <= v <= 1200 for v in levels)
    for i in range(3):
        single = gym.make("ShipCourse-v0", scenario="paper-random")
        single.reset(seed=42 + i)
        assert single.unwrapped.episode_scenario == venv.episode_scenarios[i]
    venv.reset(seed=[7, 7, 8])
    a, b, c = venv.episode_scenarios
    assert a == b and a != c
    venv2 = ShipCourseVectorEnv(num_envs=3, scenario="paper-random")
    venv2.reset(seed=42)
    venv.reset(seed=42)
    assert venv.episode_scenarios == venv2.episode_scenarios


def test_reset_mask_resets_only_masked_envs():
    venv = ShipCourseVectorEnv(num_envs=3, scenario="frigate-turns")
    venv.reset(seed=0)
    for _ in range(5):
        venv.step(np.full((3, 1), 0.5, np.float32))
    mask = np.array([False, True, False])
    _, info = venv.reset(options={"reset_mask": mask})
    assert list(info["_step"]) == [False, True, False]
    assert venv.batch.steps.tolist() == [5, 0, 5]
    _, _, _, _, info = venv.step(np.zeros((3, 1), np.float32))
    assert info["step"].tolist() == [6, 1, 6]


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_envs": 0}, "num_envs"),
        ({"num_envs": 2.5}, "num_envs"),
        ({"num_envs": 2, "dt": -1.0}, "dt"),
        ({"num_envs": 2, "scenario": "atlantis"}, "valid: paper"),
        ({"num_envs": 2, "render_mode": "rgb_array"}, "render_mode"),
    ],
)
def test_bad_configuration_raises(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ShipCourseVectorEnv(**kwargs)


@pytest.mark.parametrize(
    "actions, match",
    [
        (np.zeros((3, 1), np.float32), "shape"),
        (np.array([[0.1], [np.nan]], np.float32), "finite"),
        ("left", "numeric"),
    ],
)
def test_bad_actions_raise(actions, match):
    venv = ShipCourseVectorEnv(num_envs=2)
    venv.reset(seed=0)
    with pytest.raises(ValueError, match=match):
        venv.step(actions)


def test_bad_reset_arguments_raise():
    venv = ShipCourseVectorEnv(num_envs=2)
    with pytest.raises(ValueError, match="reset_mask"):
        venv.reset(seed=0, options={"reset_mask": [True]})
    with pytest.raises(ValueError, match="unknown reset option"):
        venv.reset(seed=0, options={"teleport": 1})
    with pytest.raises(ValueError, match="seed"):
        venv.reset(seed=[1, 2, 3])
    with pytest.raises(gym.error.ResetNeeded):
        venv.step(np.zeros((2, 1), np.float32))


# ---- SB3 adapter ----------------------------------------------------------------------------
def test_sb3_adapter_matches_dummy_vec_env():
    """Same seeds, same actions: the adapter returns what SB3's DummyVecEnv of single envs does."""
    n, seed = 3, 4
    kwargs = {"scenario": "paper-random", "horizon": 0.02}
    native = make_sb3_vec_env(n_envs=n, seed=seed, monitor=False, **kwargs)
    dummy = make_vec_env("ShipCourse-v0", n_envs=n, seed=seed, env_kwargs=kwargs)
    assert isinstance(native, VecEnv)
    assert native.observation_space == dummy.observation_space
    assert native.action_space == dummy.action_space
    np.testing.assert_array_equal(native.reset(), dummy.reset())
    rng = np.random.default_rng(0)
    ends = {"term": 0, "trunc": 0}
    for _ in range(60):
        actions = rng.uniform(-0.02, 0.02, size=(n, 1)).astype(np.float32)
        actions[0] = 1.0  # env 0 crashes, the others reach the (short) horizon
        _assert_same_steps(native.step(actions), dummy.step(actions), ends)
    assert ends["term"] > 0 and ends["trunc"] > 0


def _assert_same_steps(one, other, ends, monitors=False):
    """Two SB3 step results are the same (arrays bit for bit); count the episode ends."""
    (o1, r1, d1, i1), (o2, r2, d2, i2) = one, other
    np.testing.assert_array_equal(o1, o2)
    np.testing.assert_array_equal(r1, r2)
    np.testing.assert_array_equal(d1, d2)
    for a, b in zip(i1, i2):
        assert ("terminal_observation" in a) == ("terminal_observation" in b)
        if "terminal_observation" in a:
            np.testing.assert_array_equal(a["terminal_observation"], b["terminal_observation"])
            assert a["TimeLimit.truncated"] == b["TimeLimit.truncated"]
            if monitors:  # VecMonitor sums float32 rewards, Monitor Python floats (to 1e-6)
                assert a["episode"]["l"] == b["episode"]["l"]
                assert a["episode"]["r"] == pytest.approx(b["episode"]["r"], rel=1e-5, abs=1e-5)
            ends["trunc" if a["TimeLimit.truncated"] else "term"] += 1


def test_sb3_adapter_info_keys_and_api():
    env = ShipCourseSB3VecEnv(ShipCourseVectorEnv(num_envs=2), info_keys=("t", "crashed"))
    env.seed(0)
    env.reset()
    _, _, _, infos = env.step(np.zeros((2, 1), np.float32))
    assert infos[0]["t"] == pytest.approx(0.001) and infos[1]["crashed"] is False
    assert env.get_attr("dt") == [0.001, 0.001]
    assert env.env_is_wrapped(gym.Wrapper) == [False, False]
    assert env.get_attr("render_mode") == [None, None]


@pytest.mark.parametrize("algo", [PPO, SAC])
def test_short_sb3_training_run_on_adapter(algo):
    env = make_sb3_vec_env("frigate-turns", n_envs=4, seed=0, horizon=5.0)
    if algo is PPO:
        model = PPO("MlpPolicy", env, n_steps=32, batch_size=64, n_epochs=1, seed=0)
    else:
        model = SAC("MlpPolicy", env, learning_starts=16, batch_size=32, seed=0)
    model.learn(total_timesteps=256)
    assert model.num_timesteps >= 256
    # The VecMonitor saw finished episodes (horizon 5 s = 50 steps), so the logger has returns.
    assert len(model.ep_info_buffer) > 0
    obs = env.reset()
    action, _ = model.predict(obs, deterministic=True)
    assert action.shape == (4, 1) and np.all(np.abs(action) <= 1.0)


def test_sb3_adapter_with_info_keys_steps_like_without():
    """Both adapter paths (with per-env info keys, and the lean one) give the same arrays."""
    kwargs = {"scenario": "paper", "horizon": 0.01}
    lean = make_sb3_vec_env(n_envs=2, seed=1, monitor=False, **kwargs)
    rich = make_sb3_vec_env(n_envs=2, seed=1, monitor=False, info_keys=("step",), **kwargs)
    np.testing.assert_array_equal(lean.reset(), rich.reset())
    ended = 0
    for _ in range(25):
        actions = np.array([[1.0], [0.0]], np.float32)  # env 0 crashes, env 1 truncates
        o1, r1, d1, i1 = lean.step(actions)
        o2, r2, d2, i2 = rich.step(actions)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        assert all(
            ("terminal_observation" in a) == ("terminal_observation" in b) for a, b in zip(i1, i2)
        )
        assert all("step" in info for info in i2)
        ended += int(d1.sum())
        if d2[1]:
            assert rich.reset_infos[1] == {"step": 0}
    assert ended > 2


def test_num_envs_out_of_range_is_a_value_error():
    for n in (0, 10**7):
        with pytest.raises(ValueError, match="num_envs"):
            gym.make_vec("ShipCourse-v0", num_envs=n)


@pytest.mark.parametrize(
    ("scenario", "overrides", "action", "amplitude"),
    [
        # 30 steps a episode, decisions of 4: truncation and crashes inside a decision
        ("paper", {"horizon": 0.03}, {"mode": "rate", "rate": 50.0, "repeat": 4}, 0.3),
        ("paper-random", {"horizon": 0.05}, {"mode": "accel", "scale": 0.5, "repeat": 3}, 1e-4),
        # noise drawn at every step: an ended env must draw nothing while the others run on
        ("frigate-waves-random", {"horizon": 2.0}, {"power": 2.0, "repeat": 3}, 0.3),
    ],
)
def test_native_repeat_matches_dummy_vec_env(scenario, overrides, action, amplitude):
    """train.py --vec native with a held action (repeat > 1) gives the transitions of
    --vec dummy (DummyVecEnv of LearnerAction envs): observations, summed rewards, episode
    ends, terminal observations and the monitors' episode returns and lengths (in decisions)."""
    from shipcourse.training.env import make_vec_env as training_vec_env

    n, seed = 3, 7
    venvs = [
        training_vec_env(scenario, n, seed, vec, overrides, action) for vec in ("native", "dummy")
    ]
    for venv in venvs:
        venv.seed(seed)  # both reset env i with seed + i
    np.testing.assert_array_equal(venvs[0].reset(), venvs[1].reset())
    rng = np.random.default_rng(1)
    ends = {"term": 0, "trunc": 0}
    for _ in range(40):
        actions = rng.uniform(-amplitude, amplitude, size=(n, 1)).astype(np.float32)
        actions[0] = 1.0 if scenario.startswith("paper") else actions[0]  # crashes the paper plant
        _assert_same_steps(*(venv.step(actions) for venv in venvs), ends, monitors=True)
    assert ends["trunc"] > 0
    assert ends["term"] > 0 or not scenario.startswith("paper")


def test_native_repeat_needs_the_adapter_right_below():
    from agents.action_map import ActionMap
    from shipcourse.training.env import VecLearnerAction

    with pytest.raises(ValueError, match="repeat > 1 on a VecMonitor"):
        VecLearnerAction(make_sb3_vec_env(n_envs=2), ActionMap(repeat=2))
    held = VecLearnerAction(make_sb3_vec_env(n_envs=2, monitor=False), ActionMap(repeat=2))
    held.reset()
    vector_env = held.venv.venv
    with pytest.raises(ValueError, match="only envs whose episode has ended"):
        vector_env.step_arrays(np.zeros((2, 1)), defer=np.array([True, False]))
