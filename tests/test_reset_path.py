"""The fast reset path (a fixed scenario without options reuses its parameter row and draws
nothing) gives exactly what the full path gives: same observation, info and following steps."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import ship_course_env  # noqa: F401  (registers the env)
from ship_course_env import list_scenarios
from ship_course_env.env import generator_state, restore_generator

# Fixed and randomized presets, one with a command delay (its delay line is reset too).
CASES = [(name, {}) for name in list_scenarios()] + [("paper", {"action_delay": 0.003})]


def episode(env, seed=None, options=None, steps=30, scale=0.02):
    """Reset, then ``steps`` steps of a fixed action sequence (stopping at an episode end)."""
    obs, info = env.reset(seed=seed, options=options)
    out = [(obs, dict(info))]
    actions = scale * np.sin(0.7 * np.arange(steps)).astype(np.float32)
    for a in actions:
        obs, reward, terminated, truncated, info = env.step(np.array([a], np.float32))
        out.append((obs, dict(info), reward))
        if terminated or truncated:
            break
    return out


def assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x[0], y[0])
        assert x[1] == y[1]  # every info key, exactly
        assert x[2:] == y[2:]


@pytest.mark.parametrize(("scenario", "overrides"), CASES)
def test_repeated_resets_equal_a_reset_that_rebuilds_the_row(scenario, overrides):
    # The env under test resets again and again (crashing first: the row holds a crashed,
    # advanced state); the reference rebuilds the parameter row from the scenario each time.
    env = gym.make("ShipCourse-v0", scenario=scenario, **overrides).unwrapped
    ref = gym.make("ShipCourse-v0", scenario=scenario, **overrides).unwrapped
    episode(env, seed=3, scale=1.0)
    ref.reset(seed=0)
    for _ in range(3):
        state = generator_state(env.np_random)
        restore_generator(ref.np_random, state)
        ref.batch.scenarios[0] = None  # forget the row: recompute parameters and start values
        assert_same(episode(env, scale=1.0), episode(ref, scale=1.0))
    # Same-seed resets give the first episode again.
    assert_same(episode(env, seed=11), episode(ref, seed=11))


@pytest.mark.parametrize("scenario", ["paper", "frigate-waves", "mariner-slowdown"])
def test_fast_reset_equals_the_full_path(scenario):
    # Options that change nothing send the reset through episode_scenario and a new (equal)
    # scenario object; no options take the fast path. Both must give the same episode.
    env = gym.make("ShipCourse-v0", scenario=scenario).unwrapped
    sc = env.scenario
    same = {"initial_yaw": sc.initial_yaw, "initial_yaw_rate": sc.initial_yaw_rate}
    for seed in (0, 5):
        full = episode(env, seed=seed, options=same)
        assert env.episode_scenario == sc and env.episode_scenario is not sc
        fast = episode(env, seed=seed)
        assert env.episode_scenario is sc
        assert_same(full, fast)


def test_plain_reset_after_options_returns_to_the_scenario():
    # Options change the start, the delay and the plant; the next reset without options must
    # not keep any of them (the cached row belongs to the options' episode, not the scenario's).
    env = gym.make("ShipCourse-v0").unwrapped
    fresh = gym.make("ShipCourse-v0").unwrapped
    opts = {"initial_yaw": 0.05, "action_delay": 0.002, "model_error": (0.1, 0.1, 0.1)}
    with_opts = episode(env, seed=2, options=opts)
    assert with_opts[0][1]["yaw"] == 0.05 and with_opts[1][1]["plant_phi1"] != 100.0
    assert_same(episode(env, seed=2), episode(fresh, seed=2))


@pytest.mark.parametrize("bit_generator", ["PCG64", "PCG64DXSM", "MT19937", "Philox", "SFC64"])
def test_generator_state_is_a_copy(bit_generator):
    # generator_state returns numpy's state dict without a deepcopy: numpy must build a new one
    # (with new arrays) on every access, or drawing after saving would change the saved state.
    rng = np.random.Generator(getattr(np.random, bit_generator)(7))
    rng.random(3)
    state = generator_state(rng)
    snapshot = repr(state)
    first = rng.random(5)
    assert repr(state) == snapshot
    restore_generator(rng, state)
    np.testing.assert_array_equal(rng.random(5), first)


def test_a_restored_run_state_rebinds_the_cached_rows():
    # A checkpoint's run state replaces arrays of the batch (the delay line when its width
    # differs) and its scenarios: the bound kernel arguments and the cached start values must
    # follow, mid-episode and in the fast-path resets after it.
    pytest.importorskip("stable_baselines3")
    from shipcourse.training import run_state as rs

    a, b = (gym.make("ShipCourse-v0").unwrapped for _ in range(2))
    a.reset(seed=1, options={"action_delay": 0.004})  # a's delay line is 4 wide, b's 1
    b.reset(seed=2)
    actions = 0.01 * np.cos(np.arange(40)).astype(np.float32).reshape(-1, 1)
    for u in actions[:3]:
        a.step(u)
    rs._restore_ship_env(b, rs._ship_env_state(a))
    assert b.batch._delay_line.shape == a.batch._delay_line.shape
    for u in actions[3:]:
        out_a, out_b = a.step(u), b.step(u)
        np.testing.assert_array_equal(out_a[0], out_b[0])
        assert out_a[1:] == out_b[1:]
        if out_a[2] or out_a[3]:  # open loop, the paper plant crashes
            break
    assert_same(episode(b), episode(a))  # the next episodes too
    assert_same(episode(b, scale=1.0), episode(a, scale=1.0))


def test_packed_views_tile_the_buffers():
    # Every float and int array of a batch is a view of one block of its buffer: no gaps, no
    # overlap, C-contiguous, in ``_FLOAT_FIELDS`` / ``_INT_FIELDS`` order, the per-ship shapes.
    from ship_course_env import batch as sb

    n = 3
    b = sb.ShipBatch(n, 0.001, 10, False)
    for buffer, fields in ((b._floats, sb._FLOAT_FIELDS), (b._ints, sb._INT_FIELDS)):
        start = buffer.__array_interface__["data"][0]
        offset = 0
        for name, shape in fields:
            view = getattr(b, name)
            assert view.shape == (n, *shape) and view.flags.c_contiguous
            assert view.dtype == buffer.dtype and np.shares_memory(view, buffer)
            assert view.__array_interface__["data"][0] == start + offset * buffer.itemsize
            offset += view.size
        assert offset == buffer.size


@pytest.mark.parametrize(
    ("scenario", "overrides"),
    [("frigate-waves-random", {"horizon": 2.0}), ("paper", {"action_delay": 0.002})],
)
def test_packed_step_equals_the_kernel_on_the_arrays(scenario, overrides, monkeypatch):
    # The batch steps through its two buffers; the step kernel called with the separate arrays
    # (as compiled loops call it, through step_arguments) gives the same bits, across resets.
    from ship_course_env import batch as sb
    from ship_course_env.scenarios import episode_scenario, make_scenario

    base = make_scenario(scenario, **overrides)
    n = 3
    packed, split = (sb.ShipBatch(n, base.dt, base.substeps, False) for _ in range(2))

    def step(action, active, *_buffers):
        sb.step_kernel(action, active, *split.step_arguments())

    def both(call):
        call(packed, 0)
        with monkeypatch.context() as m:
            m.setattr(sb, "_step_packed", step)
            call(split, 1)
        for name, value in packed.row_arrays().items():
            np.testing.assert_array_equal(value, getattr(split, name), err_msg=name)
        np.testing.assert_array_equal(packed.crashed, split.crashed)
        np.testing.assert_array_equal(packed.obs, split.obs)

    rngs = [[np.random.default_rng(i) for i in range(n)] for _ in range(2)]
    episodes = [episode_scenario(base, np.random.default_rng(10 + i), None) for i in range(n)]
    for i, sc in enumerate(episodes):
        both(lambda b, j, i=i, sc=sc: b.reset_row(i, sc, rngs[j][i]))
    crashes = 0
    for k in range(60):
        action = np.full(n, 0.3 * np.sin(0.4 * k))
        action[0] = 1.0  # the paper plant crashes
        both(lambda b, j, action=action: b.step(action, rngs[j]))
        for i in np.flatnonzero(packed.crashed | (packed.steps >= packed.n_steps)):
            crashes += 1
            both(lambda b, j, i=i: b.reset_row(int(i), episodes[i], rngs[j][i]))
    assert crashes > 0
