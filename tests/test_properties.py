"""Property-based tests (Hypothesis) of ``ShipCourse-v0``: contracts that must hold for any input.

Inputs drawn: every scenario of ``list_scenarios()``; overridden parameters; action sequences of
five kinds (extremes and out-of-range values that get clipped, bang-bang with random switching,
tiny values down to float32 subnormals and -0.0, uniform random, and mixtures); random seeds;
action containers of several types (float32/float64 arrays, lists, scalars).

Parameter draws, two tiers (``PHYSICAL`` and ``DOCUMENTED`` below):

* physical subranges: values a user would plausibly set (a few percent to a few times the
  preset, e.g. ``dt`` 0.1 to 5 ms on the paper plant and 20 ms to 1 s on the ships, rudder
  limits of 5 to 45 deg on ships, noise up to a few times the presets);
* the whole documented range ``scenario_checks.RANGES`` (including its end points, log-uniform over
  decades), where the physics may be silly (``dt = 10 s``, ``phi1 = 1e4``, ``wave_omega = 100``)
  but the contract still holds: finite observations, a crash instead of an overflow, no exception.

Episodes are kept short (``horizon`` overridden to at most 300 steps, just past the 256-step
noise chunk of the batch) so the suite runs in CI in a
few minutes; the example counts come from the Hypothesis profile (see ``conftest.py``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
import warnings
from typing import Any

import gymnasium as gym
import numpy as np
import pytest
from conftest import examples
from hypothesis import HealthCheck, given, note, settings
from hypothesis import strategies as st

from agents import list_agents
from agents.learned import LEARNED_AGENTS
from agents.residual import LEARNERS
from ship_course_env import list_scenarios
from ship_course_env.reward import reward_bounds
from ship_course_env.scenario_checks import RANGES, REFERENCE_RANGES, SCHEDULE_RANGES
from ship_course_env.scenarios import make_scenario

SCENARIOS = list_scenarios()
PAPER_FAMILY = {s for s in SCENARIOS if s.startswith("paper")}
SHIP_FAMILY = {s for s in SCENARIOS if s.startswith("frigate")}  # scenarios with a ship model
DEG = math.pi / 180.0
MAX_STEPS = 300  # > NOISE_CHUNK (256): noise buffer refills happen inside episodes
F32_MAX = float(np.finfo(np.float32).max)
F32_TINY = float(np.finfo(np.float32).smallest_subnormal)

# ---- strategies -------------------------------------------------------------------------------
finite = {"allow_nan": False, "allow_infinity": False}


def _uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    return st.floats(lo, hi, **finite)


def _log_uniform(lo: float, hi: float) -> st.SearchStrategy[float]:
    """Log-uniform on [lo, hi] (lo > 0), so every decade of a wide range is visited."""
    return st.floats(math.log10(lo), math.log10(hi), **finite).map(
        lambda x: min(max(10.0**x, lo), hi)
    )


# Physical subranges, per scenario family (paper: the Fu et al. plant; ship: frigate and mariner).
PHYSICAL: dict[str, dict[str, st.SearchStrategy[Any]]] = {
    "paper": {
        "phi1": _uniform(-200.0, 200.0),
        "phi2": _uniform(-200.0, 200.0),
        "ref_amplitude_scale": _uniform(0.0, 3.0),
        "ref_frequency_scale": _uniform(0.1, 3.0),
        "initial_yaw": _uniform(-1.0, 1.0),
        "initial_yaw_rate": _uniform(-0.5, 0.5),
        "rudder_max": _log_uniform(0.1, 100.0),
        "rudder_rate_max": st.one_of(st.just(math.inf), _log_uniform(1.0, 1e4)),
        "servo_time_constant": st.one_of(st.just(0.0), _log_uniform(1e-4, 0.1)),
        "rate_action_scale": _log_uniform(1.0, 1e4),
        "crash_yaw_rate": _uniform(0.5, 10.0),
        "reward_sigma": _log_uniform(0.01, 5.0),
        "phi0_level": _uniform(100.0, 2000.0),
        "phi0_offset": _uniform(1.001, 3.0),
        "phi0_phase": _uniform(0.0, 2 * math.pi),
        "yaw_noise_std": _uniform(0.0, 0.01),
        "yaw_rate_noise_std": _uniform(0.0, 0.01),
    },
    "ship": {
        "ref_amplitude_scale": _uniform(0.0, 3.0),
        "ref_frequency_scale": _uniform(0.1, 3.0),
        "initial_yaw": _uniform(-30 * DEG, 30 * DEG),
        "initial_yaw_rate": _uniform(-0.01, 0.01),
        "rudder_max": _uniform(5 * DEG, 45 * DEG),
        "rudder_rate_max": st.one_of(st.just(math.inf), _uniform(1 * DEG, 20 * DEG)),
        "servo_time_constant": _uniform(0.0, 5.0),
        "rate_action_scale": _uniform(1 * DEG, 20 * DEG),
        "wave_std": _uniform(0.0, 1e-3),
        "wave_omega": _uniform(0.3, 2.0),
        "wave_damping": _uniform(0.05, 1.0),
        "wind_std": _uniform(0.0, 1e-3),
        "wind_time_constant": _uniform(10.0, 1000.0),
        "yaw_noise_std": _uniform(0.0, 1 * DEG),
        "yaw_rate_noise_std": _uniform(0.0, 0.1 * DEG),
        "crash_yaw_rate": _uniform(0.05, 1.0),
        "reward_sigma": _uniform(1 * DEG, 20 * DEG),
        "heading_scale": _uniform(1 * DEG, 60 * DEG),
    },
    "common": {
        "rudder_penalty": _uniform(0.0, 0.5),
        "survival_bonus": _uniform(0.0, 1.0),
        "action_mode": st.sampled_from(["angle", "rate"]),
        "model_error": st.one_of(_uniform(-0.5, 0.5), st.tuples(*[_uniform(-0.5, 0.5)] * 3)),
        "model_error_random": st.booleans(),
    },
}
SHIP_ONLY = {"speed": _uniform(6.0, 12.0)}  # the frigate's data cover 6 to 12 m/s
MARINER_ONLY = {
    "phi1": _uniform(-0.1, 0.0),
    "phi2": _uniform(-0.1, 0.0),
    "phi0_speed_ratio": _uniform(0.05, 1.0),
    "phi0_t_start": _uniform(0.0, 100.0),
    "phi0_duration": _uniform(1.0, 500.0),
}


def _documented(name: str, bounds: tuple[float, float, bool] | None = None) -> st.SearchStrategy:
    """Any value of ``RANGES[name]`` (or ``bounds``): end points, zero, log-uniform in between."""
    lo, hi, low_open = RANGES[name] if bounds is None else bounds
    points = [v for v in (lo, hi, 0.0) if lo <= v <= hi and not (low_open and v == lo)]
    if low_open:  # the open end itself: the smallest allowed value (5e-324 above 0)
        points.append(math.nextafter(lo, math.inf))
    top = 1e12 if math.isinf(hi) else hi
    inner = []
    if top > 0:
        inner.append(_log_uniform(max(lo, 1e-12), top))
    if lo < 0:
        inner.append(_log_uniform(1e-12, -lo).map(lambda x: -x))
    return st.one_of(st.sampled_from(points), *inner)


# The documented tier leaves out the time grid (drawn separately, with a step budget; the command
# delay is a whole number of its steps) and the fields that a scenario rejects (a ship model sets
# phi1 and phi2; speed needs a ship model).
DOCUMENTED_FIELDS = [
    k for k in RANGES if k not in ("dt", "horizon", "substeps", "speed", "action_delay")
]


def _field_strategies(scenario: str) -> dict[str, st.SearchStrategy[Any]]:
    """Documented-range strategies for every keyword of ``scenario``."""
    base = make_scenario(scenario)
    table: dict[str, st.SearchStrategy[Any]] = {
        k: _documented(k) for k in DOCUMENTED_FIELDS if not (base.ship and k in ("phi1", "phi2"))
    }
    if base.ship:
        table["speed"] = _uniform(6.0, 12.0)
    for prefix, obj, ranges in (
        ("phi0_", base.phi0_schedule, SCHEDULE_RANGES),
        ("ref_", base.reference, REFERENCE_RANGES),
    ):
        for f in dataclasses.fields(obj):
            if base.ship and prefix + f.name == "phi0_value":
                continue
            one = _documented(prefix + f.name, ranges[f.name])
            default = getattr(obj, f.name)
            if isinstance(default, tuple):
                # Course-change times are documented in increasing order (unsorted: refused).
                order = sorted if prefix + f.name == "ref_times" else list
                table[prefix + f.name] = st.lists(
                    one, min_size=len(default), max_size=len(default)
                ).map(lambda v, order=order: tuple(order(v)))
            else:
                table[prefix + f.name] = one
    return table


@st.composite
def time_grid(draw, scenario: str, documented: bool = False) -> dict[str, Any]:
    """``dt``, ``substeps`` and a ``horizon`` of 1 to ``MAX_STEPS`` steps."""
    if documented:
        dt = draw(_documented("dt"))
        substeps = draw(st.integers(1, 50))
    elif scenario in PAPER_FAMILY:
        dt = draw(_log_uniform(1e-4, 5e-3))
        substeps = draw(st.integers(1, 20))
    else:
        dt = draw(_log_uniform(0.02, 1.0))
        substeps = draw(st.integers(1, 10))
    n = draw(st.integers(1, MAX_STEPS))
    delay = draw(st.integers(0, 3)) * dt
    return {"dt": dt, "substeps": substeps, "horizon": n * dt, "action_delay": delay}


@st.composite
def physical_overrides(draw, scenario: str) -> dict[str, Any]:
    family = "paper" if scenario in PAPER_FAMILY else "ship"
    table = {**PHYSICAL[family], **PHYSICAL["common"]}
    if scenario in SHIP_FAMILY:
        table.update(SHIP_ONLY)
    if scenario.startswith("mariner"):
        table.update(MARINER_ONLY)
    keys = draw(st.lists(st.sampled_from(sorted(table)), unique=True, max_size=8))
    overrides = {k: draw(table[k]) for k in keys}
    overrides.update(draw(time_grid(scenario)))
    return _crash_never_pays(scenario, overrides)


def _crash_never_pays(scenario: str, overrides: dict[str, Any]) -> dict[str, Any]:
    """Keep ``rudder_penalty <= survival_bonus``, which ``make`` requires (else crashing pays)."""
    if "rudder_penalty" in overrides or "survival_bonus" in overrides:
        preset = make_scenario(scenario)
        bonus = overrides.get("survival_bonus", preset.survival_bonus)
        penalty = overrides.get("rudder_penalty", preset.rudder_penalty)
        overrides["rudder_penalty"] = min(penalty, bonus)
    return overrides


@st.composite
def documented_overrides(draw, scenario: str) -> dict[str, Any]:
    table = _field_strategies(scenario)
    keys = draw(st.lists(st.sampled_from(sorted(table)), unique=True, max_size=10))
    overrides = {k: draw(table[k]) for k in keys}
    if draw(st.booleans()):
        overrides["model_error"] = draw(
            st.one_of(st.sampled_from([-0.9, 0.9]), _uniform(-0.9, 0.9))
        )
        overrides["model_error_random"] = draw(st.booleans())
    overrides["action_mode"] = draw(st.sampled_from(["angle", "rate"]))
    overrides.update(draw(time_grid(scenario, documented=True)))
    return _crash_never_pays(scenario, overrides)


EXTREMES = [-1.0, 1.0, -1.0000001, 1.5, -3.0, 1e6, -1e6, F32_MAX, -F32_MAX]
TINY = st.one_of(
    st.sampled_from([0.0, -0.0, F32_TINY, -F32_TINY, 1e-38, -1e-30]),
    st.floats(-1e-6, 1e-6, allow_subnormal=True, **finite),
)


@st.composite
def action_values(draw, max_len: int = MAX_STEPS) -> list[float]:
    """A sequence of action values of one of five kinds (stated in the module docstring)."""
    kind = draw(st.sampled_from(["extreme", "bang-bang", "tiny", "random", "mixed"]))
    n = draw(st.integers(1, max_len))
    note(f"action kind {kind}, {n} steps")
    if kind == "extreme":
        return draw(st.lists(st.sampled_from(EXTREMES), min_size=n, max_size=n))
    if kind == "bang-bang":
        period = draw(st.integers(1, 50))
        amplitude = draw(st.one_of(st.just(1.0), _uniform(1e-3, 1.0), st.just(10.0)))
        first = draw(st.sampled_from([1.0, -1.0]))
        return [first * amplitude * (1 if (k // period) % 2 == 0 else -1) for k in range(n)]
    if kind == "tiny":
        return draw(st.lists(TINY, min_size=n, max_size=n))
    if kind == "random":
        seed = draw(st.integers(0, 2**32 - 1))
        return np.random.default_rng(seed).uniform(-1.0, 1.0, n).tolist()
    elem = st.one_of(st.sampled_from(EXTREMES), TINY, _uniform(-1.0, 1.0))
    return draw(st.lists(elem, min_size=n, max_size=n))


CONTAINERS = {
    "f32": lambda a: np.array([a], dtype=np.float32),
    "f64": lambda a: np.array([a], dtype=np.float64),
    "list": lambda a: [a],
    "scalar": lambda a: a,
    "f32-0d": lambda a: np.float32(a),
}
containers = st.sampled_from(sorted(CONTAINERS))
seeds = st.one_of(st.integers(0, 2**32 - 1), st.integers(0, 10))


# ---- checks -----------------------------------------------------------------------------------
def check_obs(env: gym.Env, obs: np.ndarray) -> None:
    assert isinstance(obs, np.ndarray) and obs.dtype == np.float32, (type(obs), obs.dtype)
    assert np.all(np.isfinite(obs)), obs
    assert env.observation_space.contains(obs), obs


def check_info(info: dict[str, Any]) -> None:
    assert isinstance(info["crashed"], bool)
    for key, value in info.items():
        if key == "crashed":
            continue
        assert isinstance(value, (int, float)) and not isinstance(value, bool), (key, value)
        assert math.isfinite(value), (key, value)


def check_obs_table(obs: np.ndarray, info: dict[str, Any], scales: tuple[float, ...]) -> None:
    """The observation is what the env docstring's table says (clipped to +-10); ``scales`` is
    the episode scenario's ``scales()`` (a zero scale gives inf/nan: that entry is skipped)."""
    h, r, a = (np.float64(x) for x in scales)
    with np.errstate(all="ignore"):
        expected = _obs_expected(info, h, r, a)
    for k, value in enumerate(expected):
        if value is None or not math.isfinite(value):
            continue
        want = float(np.float32(min(max(value, -10.0), 10.0)))
        # pytest.approx(want, rel=1e-5, abs=1e-6), written out: approx cost ~0.17 ms a call,
        # 8 calls a step, about half of every single-env property's time.
        got = float(obs[k])
        assert abs(got - want) <= max(1e-5 * abs(want), 1e-6), (k, got, value)


def _obs_expected(info: dict[str, Any], h: np.float64, r: np.float64, a: np.float64) -> list:
    return [
        info["error"] / h,
        (info["yaw_rate"] - info["yaw_ref_dot"]) / r,
        info["yaw_ref"] / h,
        info["yaw_ref_dot"] / r,
        info["yaw_ref_ddot"] / a,
        None,  # phi0 / max phi0: the max is sampled over the horizon, not a closed form
        info["rudder"] / info["rudder_max"],
        info["action"],
    ]


def run_episode(
    env: gym.Env, seed: int | None, values: list[float], container: str = "f32"
) -> list[tuple[Any, ...]]:
    """Reset with ``seed``, step through ``values``, check every contract; return the trace."""
    wrap = CONTAINERS[container]
    obs, info = env.reset(seed=seed)
    check_obs(env, obs)
    check_info(info)
    sc = env.unwrapped.episode_scenario
    scales = sc.scales()
    check_obs_table(obs, info, scales)
    low, high = reward_bounds(sc.survival_bonus, sc.rudder_penalty)
    trace: list[tuple[Any, ...]] = [(obs.tobytes(), tuple(sorted(info.items())))]
    for value in values:
        obs, reward, terminated, truncated, info = env.step(wrap(value))
        check_obs(env, obs)
        check_info(info)
        assert isinstance(reward, float) and math.isfinite(reward)
        assert low <= reward <= high, (reward, low, high)
        assert isinstance(terminated, bool) and isinstance(truncated, bool)
        # A blow-up ends as a termination with `crashed`, and only then.
        assert terminated == info["crashed"]
        if terminated:
            assert not truncated and reward == 0.0
            assert 0.0 <= info["crash_time"] <= info["t"]
        else:
            assert abs(info["yaw_rate_true"]) <= sc.crash_yaw_rate, info
        # Truncation exactly at the horizon, for any dt; time advances by dt per step.
        assert truncated == (not terminated and info["step"] >= sc.n_steps)
        if not terminated:
            want_t = info["step"] * sc.dt  # pytest.approx(want_t, rel=1e-12), written out
            assert abs(info["t"] - want_t) <= max(1e-12 * abs(want_t), 1e-12), (info["t"], want_t)
        check_obs_table(obs, info, scales)
        trace.append((obs.tobytes(), reward, terminated, truncated, tuple(sorted(info.items()))))
        if terminated or truncated:
            break
    return trace


def make(scenario: str, **overrides: Any) -> gym.Env:
    with warnings.catch_warnings():
        # Gymnasium's passive env checker warns (not raises) on contract breaches: make them fail.
        warnings.simplefilter("error", UserWarning)
        return gym.make("ShipCourse-v0", scenario=scenario, **overrides)


# ---- properties: single env ---------------------------------------------------------------------
@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.5))
@given(data=st.data(), seed=seeds, container=containers)
def test_contract_holds_with_physical_overrides(scenario, data, seed, container):
    """Finite float32 observations inside the Box, bounded rewards, finite info, crash semantics."""
    overrides = data.draw(physical_overrides(scenario), label="overrides")
    values = data.draw(action_values(), label="actions")
    env = make(scenario, **overrides)
    with warnings.catch_warnings():
        warnings.simplefilter("error", UserWarning)
        run_episode(env, seed, values, container)


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.5))
@given(data=st.data(), seed=seeds)
def test_contract_holds_over_documented_ranges(scenario, data, seed):
    """The same contract anywhere in ``scenario_checks.RANGES``, where the physics may be extreme."""
    overrides = data.draw(documented_overrides(scenario), label="overrides")
    values = data.draw(action_values(), label="actions")
    env = make(scenario, **overrides)
    run_episode(env, seed, values)


@settings(max_examples=examples(1.0))
@given(
    action=st.one_of(st.floats(0.01, 1.0), st.floats(-1.0, -0.01)),
    dt=_log_uniform(1e-4, 5e-3),
    substeps=st.integers(1, 20),
    level=_uniform(500.0, 2000.0),
    phi2=_uniform(1.0, 1e4),
)
def test_paper_blow_up_is_a_crash_never_an_exception(action, dt, substeps, level, phi2):
    """A held rudder of >= 1% on the paper plant escapes in finite time: it must end as a crash."""
    env = make("paper", dt=dt, substeps=substeps, horizon=0.5, phi0_level=level, phi2=phi2)
    trace = run_episode(env, 0, [action] * math.ceil(0.5 / dt))
    _, reward, terminated, truncated, info = trace[-1]
    assert terminated and not truncated and reward == 0.0
    assert dict(info)["crashed"] is True


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.25))
@given(data=st.data(), seed=seeds, container=containers)
def test_same_seed_same_actions_bit_identical(scenario, data, seed, container):
    """Two fresh envs, and one env reused after another episode, give bit-identical traces."""
    overrides = data.draw(physical_overrides(scenario), label="overrides")
    values = data.draw(action_values(), label="actions")
    other_seed = data.draw(seeds, label="seed of the episode before")
    a, b = make(scenario, **overrides), make(scenario, **overrides)
    first = run_episode(a, seed, values, container)
    second = run_episode(b, seed, values, container)
    assert first == second
    # State must not leak from one episode to the next: reuse `a` after another episode.
    run_episode(a, other_seed, values[::-1], container)
    assert run_episode(a, seed, values, container) == first
    # Later episodes without a seed continue the seeded generator deterministically.
    assert run_episode(a, None, values) == run_episode(b, None, values)


@pytest.mark.parametrize("scenario", sorted(s for s in SCENARIOS if s.endswith("-random")))
@settings(max_examples=examples(0.1))
@given(seed=seeds)
def test_randomized_draws_stay_in_their_tables(scenario, seed):
    """Randomized variants draw every parameter of their table inside its documented range."""
    env = make(scenario, horizon=1.0)
    env.reset(seed=seed)
    sc = env.unwrapped.episode_scenario
    base = make_scenario(scenario)
    for key, low, high in base.randomization:
        value = getattr(sc.phi0_schedule, key[5:]) if key.startswith("phi0_") else getattr(sc, key)
        assert low <= value <= high, (key, value, low, high)


def test_rate_limited_rudder_stays_within_its_limit_regression():
    """Found by test_vector_contract_and_determinism (thorough profile): without a servo, the
    rate-limited rudder rounded one ulp past rudder_max and the reward fell to -5.6e-17, below
    its bound s - c = 0 (fixed in dynamics.rudder_at)."""
    env = make("frigate-turns", servo_time_constant=0.0, dt=10.0, substeps=1, horizon=20.0,
               initial_yaw=-100.0)  # fmt: skip
    env.reset(seed=0)
    for action in (-0.5, 1.0):
        _, reward, _, _, info = env.step(np.array([action], np.float32))
        assert abs(info["rudder"]) <= info["rudder_max"]
        assert reward >= 0.0


# ---- properties: invalid input -------------------------------------------------------------
@settings(max_examples=examples(1.0))
@given(
    scenario=st.sampled_from(SCENARIOS),
    bad=st.one_of(
        st.sampled_from([math.nan, math.inf, -math.inf]).map(lambda v: np.array([v], np.float32)),
        st.sampled_from([math.nan, math.inf, -math.inf]).map(lambda v: [v]),
        st.sampled_from([math.nan, math.inf, -math.inf]),
        st.sampled_from([(2,), (1, 1), (0,), (3, 1), (1, 2), (2, 2)]).map(
            lambda shape: np.zeros(shape, np.float32)
        ),
        st.lists(_uniform(-1, 1), min_size=2, max_size=5),
        st.sampled_from(["left", "", "nan", None, {}, {"rudder": 0.1}, object(), 1j]),
        st.sampled_from(["0.5", b"1", True, False, np.bool_(True)]),
        st.sampled_from(
            [np.array([True]), np.array(["0.1"]), np.array([1], object), np.array([1j])]
        ),
    ),
    steps_before=st.integers(0, 5),
)
def test_invalid_actions_raise_value_error_and_leave_env_usable(scenario, bad, steps_before):
    """NaN/inf, wrong shapes and non-numbers raise ValueError; the episode can go on after it."""
    env = make(scenario, horizon=1.0 if scenario in PAPER_FAMILY else 50.0)
    env.reset(seed=0)
    for _ in range(steps_before):
        env.step(np.zeros(1, np.float32))
    before = env.unwrapped.batch.state.copy()
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    assert np.array_equal(env.unwrapped.batch.state, before)  # a rejected action changes nothing
    obs, *_ = env.step(np.zeros(1, np.float32))
    check_obs(env, obs)


ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(-(10**12), 10**12),
    st.floats(),  # includes NaN and +-inf
    st.text(max_size=5),
    st.lists(st.floats(), max_size=4),
    st.tuples(st.floats(), st.floats(), st.floats()),
    st.lists(st.text(max_size=2), min_size=1, max_size=3),
    st.dictionaries(st.text(max_size=3), st.integers(), max_size=2),
)


def _override_keys() -> list[str]:
    from ship_course_env.scenario_checks import override_names

    keys: set[str] = set()
    for name in SCENARIOS:
        keys.update(override_names(make_scenario(name)))
    return [*sorted(keys), "warp_drive", "phi0_", "ref_", "Dt"]


@settings(max_examples=examples(3.0), suppress_health_check=[HealthCheck.too_slow])
@given(
    scenario=st.sampled_from(SCENARIOS),
    key=st.sampled_from(_override_keys()),
    value=ANY_VALUE,
)
def test_any_make_kwarg_is_valid_or_a_value_error_naming_it(scenario, key, value):
    """Any value for any keyword: either the env works (finite contract) or ValueError names it."""
    # A short episode that still holds one step of the scenario's dt (dt > horizon is refused).
    short = 0.05 if scenario in PAPER_FAMILY else 5.0
    horizon = {"horizon": short} if key not in ("horizon", "dt") else {}
    try:
        env = make(scenario, **{key: value}, **horizon)
        env.reset(seed=0)
    except ValueError as exc:
        message = str(exc)
        assert key.removeprefix("ref_").removeprefix("phi0_") in message, message
        return
    note(f"accepted {key}={value!r}")
    run_episode(env, 0, [0.01, -0.01] * 5)


@settings(max_examples=examples(1.0))
@given(
    scenario=st.sampled_from(SCENARIOS),
    options=st.dictionaries(
        st.one_of(st.sampled_from(["initial_yaw", "initial_yaw_rate", "model_error"]), st.text()),
        ANY_VALUE,
        max_size=3,
    ),
)
def test_reset_options_are_valid_or_a_value_error(scenario, options):
    """``reset(options=...)``: known keys with valid values work, anything else is a ValueError."""
    env = make(scenario, horizon=0.05 if scenario in PAPER_FAMILY else 5.0)
    try:
        obs, info = env.reset(seed=1, options=options)
    except ValueError as exc:
        message = str(exc)
        assert any(str(k) in message or repr(k) in message for k in options), message
        return
    check_obs(env, obs)
    check_info(info)


# ---- properties: agents -----------------------------------------------------------------------
AGENT_NAMES = list_agents()


#: Agents whose step costs far more than a law's few microseconds (mpc: a QP, 0.3-1.1 ms a step;
#: lqg: a Kalman update; learned agents: a network's forward pass, ~0.1 ms) draw episodes this
#: fraction as long: the same inputs (scenarios, dt, model errors, the start of every schedule),
#: without thousands of steps of their cost per example.
SHORT_EPISODE_AGENTS = {
    "mpc": 0.1,
    "lqg": 0.25,
    **dict.fromkeys([*LEARNED_AGENTS, *LEARNERS], 0.25),
}


@st.composite
def agent_episode(draw, scenario: str, length: float = 1.0) -> dict[str, Any]:
    """Short episodes: the paper case at dt 1 to 5 ms for up to 3 s, ships for up to 120 s
    (times ``length``); a plant-model mismatch of up to 20% half of the time."""
    overrides: dict[str, Any] = {}
    if scenario in PAPER_FAMILY:
        overrides["dt"] = draw(st.sampled_from([1e-3, 2e-3, 5e-3]))
        overrides["horizon"] = draw(_uniform(0.05, max(0.05, 3.0 * length)))
    else:
        overrides["horizon"] = draw(_uniform(5.0, max(5.0, 120.0 * length)))
    if draw(st.booleans()):
        overrides["model_error"] = draw(st.tuples(*[_uniform(-0.2, 0.2)] * 3))
    return overrides


@functools.cache
def _scenarios_for(agent_name: str) -> tuple[str, ...]:
    """The scenarios ``agent_name`` can be built for: every one for a scripted agent; for a
    learned one (plain or residual), those with a shipped policy file."""
    from agents import make_agent
    from agents.base import ScenarioNotSupported

    usable = []
    for scenario in SCENARIOS:
        try:
            make_agent(agent_name, make(scenario))
        except (FileNotFoundError, ImportError, ScenarioNotSupported):  # no model, extra, plant
            continue
        usable.append(scenario)
    return tuple(usable)


@pytest.mark.parametrize("agent_name", AGENT_NAMES)
@settings(max_examples=examples(0.5))
@given(data=st.data(), seed=seeds)
def test_agent_actions_finite_and_in_range_on_every_scenario(agent_name, data, seed):
    """Every agent on every scenario: finite actions inside the action space, no exception.

    Learned agents run on the scenarios they have a shipped model file for (skipped, saying so,
    when there is none)."""
    from agents import make_agent

    scenarios = _scenarios_for(agent_name)
    if not scenarios:
        pytest.skip(f"learned agent {agent_name!r}: no model file in models/")
    scenario = data.draw(st.sampled_from(scenarios), label="scenario")
    length = SHORT_EPISODE_AGENTS.get(agent_name, 1.0)
    overrides = data.draw(agent_episode(scenario, length), label="overrides")
    env = make(scenario, **overrides)
    agent = make_agent(agent_name, env)
    obs, info = env.reset(seed=seed)
    agent.reset()
    done = False
    while not done:
        action = agent.act(obs, info)
        arr = np.asarray(action)
        assert arr.shape == (1,) and np.all(np.isfinite(arr)), action
        assert env.action_space.contains(arr.astype(np.float32)), action
        obs, _, terminated, truncated, info = env.step(action)
        done = terminated or truncated
    for key, value in agent.stats.items():
        if isinstance(value, float):
            assert not math.isnan(value), (key, value)


# ---- properties: native vector env ------------------------------------------------------------
def make_vec(scenario: str, num_envs: int, **overrides: Any) -> gym.vector.VectorEnv:
    return gym.make_vec("ShipCourse-v0", num_envs=num_envs, scenario=scenario, **overrides)


@st.composite
def vector_actions(draw, num_envs: int, max_len: int = MAX_STEPS) -> np.ndarray:
    """``(steps, num_envs, 1)`` float32 actions; each env's column of its own kind."""
    # A composite's ``draw`` takes no label (hypothesis >= 6.177 refuses one); ``note`` keeps
    # which column is which in a failing example's report.
    columns = []
    for i in range(num_envs):
        columns.append(draw(action_values(max_len=max_len)))
        note(f"env {i}: {len(columns[-1])} actions")
    length = max(len(c) for c in columns)
    padded = [c + c[-1:] * (length - len(c)) for c in columns]  # hold the last value
    return np.clip(np.array(padded, dtype=np.float64).T, -F32_MAX, F32_MAX)[..., None].astype(
        np.float32
    )


def run_vector(venv, seed: int | None, actions: np.ndarray) -> list[tuple[Any, ...]]:
    """Reset, step through ``actions``; check the contract per env; return the trace."""
    obs, info = venv.reset(seed=seed)
    n = venv.num_envs
    trace: list[tuple[Any, ...]] = []

    def check(obs, info, rewards=None, terminated=None, truncated=None, resetting=None):
        assert obs.dtype == np.float32 and np.all(np.isfinite(obs))
        assert venv.observation_space.contains(obs), obs
        keys = [k for k in info if not (k.startswith("_") or k == "crashed")]
        # One finiteness check over every value (a call per key was most of the step's cost);
        # the message names the keys that fail.
        values = np.concatenate([np.ravel(np.asarray(info[k], dtype=np.float64)) for k in keys])
        assert np.all(np.isfinite(values)), [
            k for k in keys if not np.all(np.isfinite(np.asarray(info[k], dtype=np.float64)))
        ]
        if rewards is None:
            return
        assert rewards.shape == (n,) and np.all(np.isfinite(rewards))
        for i in range(n):
            sc = venv.unwrapped.episode_scenarios[i]
            low, high = reward_bounds(sc.survival_bonus, sc.rudder_penalty)
            if resetting[i]:  # NEXT_STEP autoreset: reset obs, reward 0, flags False
                assert rewards[i] == 0.0 and not terminated[i] and not truncated[i]
                continue
            assert low <= rewards[i] <= high, (i, rewards[i], low, high)
            assert bool(terminated[i]) == bool(info["crashed"][i])
            if terminated[i]:
                assert not truncated[i] and rewards[i] == 0.0
            else:
                assert abs(info["yaw_rate_true"][i]) <= sc.crash_yaw_rate

    check(obs, info)
    trace.append((obs.tobytes(), tuple((k, np.asarray(v).tobytes()) for k, v in info.items())))
    resetting = np.zeros(n, dtype=bool)
    for a in actions:
        obs, rewards, terminated, truncated, info = venv.step(a)
        check(obs, info, rewards, terminated, truncated, resetting)
        resetting = terminated | truncated
        trace.append(
            (
                obs.tobytes(),
                rewards.tobytes(),
                terminated.tobytes(),
                truncated.tobytes(),
                tuple((k, np.asarray(v).tobytes()) for k, v in info.items()),
            )
        )
    return trace


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.25))
@given(data=st.data(), seed=seeds, num_envs=st.integers(1, 5))
def test_vector_contract_and_determinism(scenario, data, seed, num_envs):
    """The native vector env: the same contract per env (through autoresets), bit-identical
    traces for the same seed and actions."""
    tier = data.draw(st.sampled_from(["physical", "documented"]), label="tier")
    strategy = physical_overrides if tier == "physical" else documented_overrides
    overrides = data.draw(strategy(scenario), label="overrides")
    actions = data.draw(vector_actions(num_envs), label="actions")
    first = run_vector(make_vec(scenario, num_envs, **overrides), seed, actions)
    second = run_vector(make_vec(scenario, num_envs, **overrides), seed, actions)
    assert first == second


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.1))
@given(data=st.data(), seed=st.integers(0, 2**31), num_envs=st.integers(1, 4))
def test_vector_env_i_matches_single_env_with_seed_plus_i(scenario, data, seed, num_envs):
    """Env ``i`` of the vector env reproduces a single env reset with ``seed + i`` (until its
    first episode ends), bit for bit: the same compiled kernel steps both."""
    overrides = data.draw(physical_overrides(scenario), label="overrides")
    actions = data.draw(vector_actions(num_envs), label="actions")
    venv = make_vec(scenario, num_envs, **overrides)
    v_obs, _ = venv.reset(seed=seed)
    singles = [make(scenario, **overrides) for _ in range(num_envs)]
    s_obs = [env.reset(seed=seed + i)[0] for i, env in enumerate(singles)]
    alive = np.ones(num_envs, dtype=bool)
    for a in actions:
        np.testing.assert_array_equal(v_obs[alive], np.array(s_obs)[alive])
        v_obs, v_r, v_term, v_trunc, v_info = venv.step(a)
        for i in np.flatnonzero(alive):
            s_obs[i], s_r, s_term, s_trunc, s_info = singles[i].step(a[i])
            assert (bool(v_term[i]), bool(v_trunc[i])) == (s_term, s_trunc), (i, s_info)
            assert v_r[i] == s_r
            assert v_info["yaw_true"][i] == s_info["yaw_true"]
            if s_term or s_trunc:
                alive[i] = False
        if not alive.any():
            break


@settings(max_examples=examples(0.5))
@given(
    num_envs=st.integers(1, 5),
    bad=st.sampled_from(["nan-row", "inf-row", "wide", "long", "short", "scalar", "text"]),
)
def test_vector_invalid_actions_raise_value_error(num_envs, bad):
    venv = make_vec("frigate-turns", num_envs, horizon=10.0)
    venv.reset(seed=0)
    good = np.zeros((num_envs, 1), np.float32)
    actions = {
        "nan-row": np.where(np.arange(num_envs)[:, None] == num_envs - 1, np.nan, good),
        "inf-row": np.where(np.arange(num_envs)[:, None] == 0, -np.inf, good),
        "wide": np.zeros((num_envs, 2), np.float32),
        "long": np.zeros((num_envs + 1, 1), np.float32),
        "short": np.zeros((max(num_envs - 1, 0), 1), np.float32) if num_envs > 1 else "x",
        "scalar": np.float32(0.0) if num_envs > 1 else np.zeros((1, 1, 1), np.float32),
        "text": "left",
    }[bad]
    with pytest.raises(ValueError, match="action"):
        venv.step(actions)
    obs, *_ = venv.step(good)  # still usable
    assert np.all(np.isfinite(obs))


@settings(max_examples=examples(0.1))  # a matplotlib frame costs ~0.3 s
@given(data=st.data(), scenario=st.sampled_from(SCENARIOS), seed=seeds)
def test_rgb_array_render_survives_any_episode(data, scenario, seed):
    """Frames are uint8 RGB of one size after reset and after any episode (crashes included)."""
    overrides = data.draw(documented_overrides(scenario), label="overrides")
    values = data.draw(action_values(max_len=40), label="actions")
    env = make(scenario, render_mode="rgb_array", **overrides)
    env.reset(seed=seed)
    first = env.render()
    run_episode(env, seed, values)
    last = env.render()
    env.close()
    for frame in (first, last):
        assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert first.shape == last.shape


reset_options = st.one_of(
    st.none(),
    st.fixed_dictionaries(
        {},
        optional={
            "initial_yaw": _uniform(-0.5, 0.5),
            "initial_yaw_rate": _uniform(-0.05, 0.05),
            "model_error": st.one_of(_uniform(-0.3, 0.3), st.tuples(*[_uniform(-0.3, 0.3)] * 3)),
        },
    ),
)


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.15))
@given(
    data=st.data(),
    episodes=st.lists(st.tuples(seeds, reset_options), min_size=2, max_size=4),
)
def test_reused_env_matches_fresh_env_for_any_reset_sequence(scenario, data, episodes):
    """Nothing of an episode (cached parameters, noise, options) leaks into the next one: a
    reused env gives, episode by episode, what a fresh env gives with the same seed and options."""
    overrides = data.draw(physical_overrides(scenario), label="overrides")
    values = data.draw(action_values(max_len=80), label="actions")
    reused = make(scenario, **overrides)
    for seed, options in episodes:
        fresh = make(scenario, **overrides)
        traces = []
        for env in (reused, fresh):
            obs, info = env.reset(seed=seed, options=options)
            trace = [(obs.tobytes(), tuple(sorted(info.items())))]
            for value in values:
                obs, r, term, trunc, info = env.step(np.array([value], np.float32))
                trace.append((obs.tobytes(), r, term, trunc, tuple(sorted(info.items()))))
                if term or trunc:
                    break
            traces.append(trace)
        assert traces[0] == traces[1], (seed, options)


@pytest.mark.parametrize("scenario", SCENARIOS)
@settings(max_examples=examples(0.05))  # DummyVecEnv deep-copies infos: slow per step
@given(
    data=st.data(),
    seed=st.integers(0, 2**31),
    num_envs=st.integers(1, 3),
    info_keys=st.sampled_from([(), ("yaw", "crashed")]),
)
def test_sb3_adapter_matches_dummy_vec_env_of_single_envs(
    scenario, data, seed, num_envs, info_keys
):
    """The SB3 adapter over the native vector env (both its paths, with and without info keys)
    gives what SB3's DummyVecEnv of single envs gives: observations, rewards, dones, same-step
    resets, ``terminal_observation`` and ``TimeLimit.truncated``."""
    pytest.importorskip("stable_baselines3")
    from stable_baselines3.common.vec_env import DummyVecEnv

    from shipcourse.training.env import make_sb3_vec_env

    overrides = data.draw(physical_overrides(scenario), label="overrides")
    actions = data.draw(vector_actions(num_envs), label="actions")
    native = make_sb3_vec_env(
        scenario, num_envs, seed=seed, monitor=False, info_keys=info_keys, **overrides
    )
    dummy = DummyVecEnv([lambda: make(scenario, **overrides)] * num_envs)
    dummy.seed(seed)
    a_obs, b_obs = native.reset(), dummy.reset()
    np.testing.assert_array_equal(a_obs, b_obs)
    for step, act in enumerate(actions):
        native.step_async(act)
        dummy.step_async(act)
        a_obs, a_r, a_done, a_info = native.step_wait()
        b_obs, b_r, b_done, b_info = dummy.step_wait()
        assert np.all(np.isfinite(a_obs)) and a_obs.dtype == np.float32
        assert np.array_equal(a_done, b_done), step
        np.testing.assert_array_equal(a_obs, b_obs, err_msg=f"step {step}")
        np.testing.assert_array_equal(a_r, b_r)
        for i in np.flatnonzero(a_done):
            np.testing.assert_array_equal(
                a_info[i]["terminal_observation"], b_info[i]["terminal_observation"]
            )
            assert a_info[i]["TimeLimit.truncated"] == b_info[i]["TimeLimit.truncated"]
