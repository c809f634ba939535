"""Value-level checks: numbers the docs promise, computed independently and compared.

* the reward at non-zero rudder and heading error, with non-default constants, at every step;
* the wind and wave processes' long-run mean and variance, the wind's innovations and the
  sensor noise, against the documented values with a stated false-alarm rate;
* the Wilson and Student-t intervals against published values;
* the robustness sweep: its metrics move with the model error in the direction physics says.

Statistical checks: each compares a statistic with its documented value in units of its standard
error and fails beyond ``Z`` = 4.89, a two-sided false-alarm probability of 1e-6 per check under
the documented model (the seeds are fixed, so a run is deterministic: these tests are not flaky,
and a change that moves a statistic by more than ~5 standard errors fails them).
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import MUTATION
from scipy import special

import ship_course_env  # noqa: F401  (registers the env)
from ship_course_env.reward import REWARD_DECADES, reward_bounds
from shipcourse.benchmark.statistics import mean_std_ci, summarize, wilson_interval

FALSE_ALARM = 1e-6
# Ships x steps of the long runs (fewer under mutation testing, where the env runs as Python).
RUN = (16, 800) if MUTATION else (64, 2000)
# scipy.special's distribution functions, which scipy.stats calls (it loads in 1 s):
# ``-ndtri(q)`` is ``norm.isf(q)``, ``chdtrc(df, x)`` is ``chi2.sf(x, df)``, ``chdtr`` its cdf.
Z = float(-special.ndtri(FALSE_ALARM / 2))  # 4.89


# ---- reward ------------------------------------------------------------------------------------
def documented_reward(error, rudder_fraction, sigma, s, c):
    """``s + (1 - s) max(0, 1 - log(1 + |e|/sigma) / log(1 + 10^D)) - c (mu/mu_max)^2``."""
    track = np.maximum(
        0.0, 1.0 - np.log(1.0 + np.abs(error) / sigma) / np.log(1.0 + 10**REWARD_DECADES)
    )
    return s + (1.0 - s) * track - c * rudder_fraction**2


def test_reward_at_nonzero_rudder_and_error_with_non_default_constants():
    s, c, sigma = 0.3, 0.25, 1e-5
    env = gym.make(
        "ShipCourse-v0",
        scenario="frigate-turns",
        survival_bonus=s,
        rudder_penalty=c,
        reward_sigma=sigma,
        horizon=120.0,
    )
    env.reset(seed=0)
    t = np.arange(1200) * 0.1
    rewards, expected, fractions, errors = [], [], [], []
    for a in 0.9 * np.sin(0.07 * t):
        _, r, _, _, info = env.step(np.array([a], np.float32))
        frac = info["rudder"] / info["rudder_max"]
        rewards.append(r)
        expected.append(documented_reward(info["error_true"], frac, sigma, s, c))
        fractions.append(frac)
        errors.append(abs(info["error_true"]))
        assert r == info["reward"]
    fractions, errors = np.abs(fractions), np.array(errors)
    # The episode covers the whole range: rudder up to 0.9 of its limit, errors from below
    # sigma to beyond 10^D sigma (where the tracking term is zero).
    assert (
        fractions.max() > 0.85
        and errors.min() < sigma
        and errors.max() > sigma * 10**REWARD_DECADES
    )
    np.testing.assert_allclose(rewards, expected, rtol=1e-12, atol=1e-15)


def test_reward_bounds():
    """Surviving steps lie in ``[s - c, 1]``, the crash step pays 0: the bounds cover both."""
    assert reward_bounds(0.3, 0.25) == (0.0, 1.0)
    assert reward_bounds(0.1, 0.3) == pytest.approx((-0.2, 1.0), abs=1e-15)
    assert reward_bounds(0.0, 0.0) == (0.0, 1.0)


def test_crash_step_pays_zero_and_ends_the_episode():
    env = gym.make("ShipCourse-v0", scenario="paper", survival_bonus=0.3, rudder_penalty=0.25)
    env.reset(seed=0)
    for _ in range(1000):
        _, r, terminated, _, info = env.step(np.array([1.0], np.float32))
        if terminated:
            break
        assert r >= 0.3 - 0.25
    assert terminated and info["crashed"] and r == 0.0


# ---- disturbances ------------------------------------------------------------------------------
def disturbance_samples(n: int, steps: int, dt: float, seed: int = 123, **overrides) -> np.ndarray:
    """The disturbance a ship feels, averaged over each control interval, from the public API.

    On the paper plant with ``phi1 = phi2 = 0`` and the rudder at zero, ``x2' = d(t)``: the yaw
    rate's increment over an interval divided by ``dt`` is the interval mean of ``d``. Returns
    ``(steps, n)``: one column per ship of a vector env (independent generators).
    """
    venv = gym.make_vec(
        "ShipCourse-v0", num_envs=n, scenario="paper", dt=dt, horizon=(steps + 1) * dt,
        phi1=0.0, phi2=0.0, crash_yaw_rate=1e4, **{"substeps": 1, **overrides},
    )  # fmt: skip
    _, info = venv.reset(seed=seed)
    rates = [info["yaw_rate_true"].copy()]
    zero = np.zeros((n, 1), np.float32)
    for _ in range(steps):
        _, _, term, trunc, info = venv.step(zero)
        assert not (term.any() or trunc.any())
        rates.append(info["yaw_rate_true"].copy())
    return np.diff(np.array(rates), axis=0) / dt


def z_score(value: float, expected: float, standard_error: float) -> float:
    return (value - expected) / standard_error


def test_wind_bias_mean_variance_and_innovations():
    """Gauss-Markov bias ``b' = -b/T + w``, stationary std ``wind_std``, sampled exactly at dt."""
    sigma, tc, dt = 3e-4, 2.0, 0.1
    b = disturbance_samples(*RUN, dt, wind_std=sigma, wind_time_constant=tc)
    a = math.exp(-dt / tc)
    n = b.size
    # Long run (AR(1) with coefficient a): standard errors of the mean and the mean square.
    se_mean = sigma / math.sqrt(n) * math.sqrt((1 + a) / (1 - a))
    se_var = sigma**2 * math.sqrt(2.0 / n * (1 + a * a) / (1 - a * a))
    assert abs(z_score(b.mean(), 0.0, se_mean)) < Z
    assert abs(z_score((b**2).mean(), sigma**2, se_var)) < Z
    # Innovations b[k+1] - a b[k] are i.i.d. N(0, sigma^2 (1 - a^2)): an exact chi-square test.
    e = b[1:] - a * b[:-1]
    chi2 = float((e**2).sum() / (sigma**2 * (1 - a * a)))
    assert special.chdtrc(e.size, chi2) > FALSE_ALARM / 2
    assert special.chdtr(e.size, chi2) > FALSE_ALARM / 2
    # The lag-one correlation is a = exp(-dt/T) (not exp(-dt T) nor 1 - dt/T): a few 1e-3 apart.
    lag1 = float((b[1:] * b[:-1]).mean() / (b**2).mean())
    assert lag1 == pytest.approx(a, abs=5e-3)
    # The stationary start: the first interval's bias over 512 independent ships.
    first = disturbance_samples(512, 1, dt, seed=7, wind_std=sigma, wind_time_constant=tc)[0]
    chi2_first = float((first**2).sum() / sigma**2)
    assert special.chdtrc(first.size, chi2_first) > FALSE_ALARM / 2
    assert special.chdtr(first.size, chi2_first) > FALSE_ALARM / 2


def test_wave_output_mean_and_variance():
    """Fossen's wave filter driven by held white noise: the output's std is ``wave_std``."""
    std, dt = 3e-4, 0.01
    # A short correlation time (w0 = 1 rad/s, lambda = 1) so that 50 s per ship is a long run.
    ships, steps = RUN[0], 5 * RUN[1] // 2
    d = disturbance_samples(
        ships, steps, dt, wave_std=std, wave_omega=1.0, wave_damping=1.0, substeps=2
    )
    # Batch means over 10 s (ten correlation times) are nearly independent: their spread gives
    # the standard errors. The interval mean over dt = 0.01 s lowers the variance by ~1e-2 of
    # itself (exact discretization), a third of one standard error here.
    batches = d.reshape(steps // 1000, 1000, ships)
    means = batches.mean(axis=1).ravel()
    squares = (batches**2).mean(axis=1).ravel()
    k = means.size
    assert abs(z_score(means.mean(), 0.0, means.std(ddof=1) / math.sqrt(k))) < Z
    assert abs(z_score(squares.mean(), std**2, squares.std(ddof=1) / math.sqrt(k))) < Z
    # The waves start developed: the first interval over 512 ships has the stationary variance.
    first = disturbance_samples(512, 1, dt, seed=7, wave_std=std, wave_omega=1.0, wave_damping=1.0)[
        0
    ]
    chi2_first = float((first**2).sum() / std**2)
    assert special.chdtrc(first.size, chi2_first) > FALSE_ALARM / 2
    assert special.chdtr(first.size, chi2_first) > FALSE_ALARM / 2


@pytest.mark.parametrize("key, true_key, option", [
    ("yaw", "yaw_true", "yaw_noise_std"),
    ("yaw_rate", "yaw_rate_true", "yaw_rate_noise_std"),
])  # fmt: skip
def test_sensor_noise_is_white_with_the_documented_std(key, true_key, option):
    std = 2e-3
    env = gym.make("ShipCourse-v0", scenario="frigate-turns", horizon=300.0, **{option: std})
    _, info = env.reset(seed=3)
    noise = [info[key] - info[true_key]]
    for _ in range(3000):
        _, _, _, _, info = env.step(np.array([0.2], np.float32))
        noise.append(info[key] - info[true_key])
    noise = np.array(noise)
    chi2 = float((noise**2).sum() / std**2)
    assert special.chdtrc(noise.size, chi2) > FALSE_ALARM / 2
    assert special.chdtr(noise.size, chi2) > FALSE_ALARM / 2
    assert abs(z_score(noise.mean(), 0.0, std / math.sqrt(noise.size))) < Z
    # white: lag-one correlation within Z standard errors (1/sqrt(n)) of zero
    assert abs(np.corrcoef(noise[1:], noise[:-1])[0, 1]) < Z / math.sqrt(noise.size)


# ---- intervals ---------------------------------------------------------------------------------
# Newcombe (1998), Statistics in Medicine 17:857-872, Table II, method 3 (Wilson score, no
# continuity correction), rounded to four decimals as published.
WILSON_PUBLISHED = [
    (81, 263, 0.2553, 0.3662),
    (15, 148, 0.0624, 0.1605),
    (0, 20, 0.0000, 0.1611),
    (1, 29, 0.0061, 0.1718),
]


@pytest.mark.parametrize("successes, n, lo, hi", WILSON_PUBLISHED)
def test_wilson_interval_matches_newcombe(successes, n, lo, hi):
    got = wilson_interval(successes, n)
    assert got == pytest.approx((lo, hi), abs=5e-5)


def test_wilson_interval_at_the_extremes_is_exact():
    assert wilson_interval(0, 7)[0] == 0.0 and wilson_interval(7, 7)[1] == 1.0
    lo, hi = wilson_interval(20, 20)
    assert (lo, hi) == pytest.approx((1 - 0.1611, 1.0), abs=5e-5)  # mirror of 0/20


def test_t_interval_matches_student_sleep_data():
    """Cushny and Peebles' sleep data (Student 1908): R's ``t.test(extra ~ group, paired=TRUE)``
    gives mean -1.58 and the 95% interval [-2.4598858, -0.7001142]."""
    g1 = [0.7, -1.6, -0.2, -1.2, -0.1, 3.4, 3.7, 0.8, 0.0, 2.0]
    g2 = [1.9, 0.8, 1.1, 0.1, -0.1, 4.4, 5.5, 1.6, 4.6, 3.4]
    r = mean_std_ci([a - b for a, b in zip(g1, g2)])
    assert r["n"] == 10 and r["mean"] == pytest.approx(-1.58, abs=1e-12)
    assert r["std"] == pytest.approx(1.2299955, abs=1e-7)
    assert r["mean"] - r["ci95"] == pytest.approx(-2.4598858, abs=1e-7)
    assert r["mean"] + r["ci95"] == pytest.approx(-0.7001142, abs=1e-7)


def test_summary_uses_both_intervals():
    episodes = [{"crashed": k < 3, "return": float(k), "rmse": 0.1} for k in range(10)]
    out = summarize(episodes)
    assert out["crash_rate"] == 0.3
    assert out["crash_rate_ci95"] == pytest.approx(list(wilson_interval(3, 10)), abs=1e-15)
    # t_{0.975, 9} = 2.262157 (standard tables); std of 0..9 is sqrt(55/6)
    half = 2.2621572 * math.sqrt(55 / 6) / math.sqrt(10)
    assert out["return"]["mean"] == 4.5 and out["return"]["ci95"] == pytest.approx(half, rel=1e-7)
    assert out["rmse"]["std"] == pytest.approx(0.0, abs=1e-15)


# ---- robustness sweep --------------------------------------------------------------------------
def test_robustness_map_moves_with_the_model_error_in_the_physical_direction():
    """``model_error`` scales the plant's coefficients while the controllers keep the nominal
    values: on the ``phi0`` and ``both`` axes more rudder authority needs less rudder (effort
    falls as the error grows), and the model-based ZD controller tracks best with the exact
    model (its RMSE at +-20 % is above the nominal one)."""
    from shipcourse.benchmark.run import run_evaluation

    res = run_evaluation(
        ["zd", "pid"],
        ["frigate-turns"],
        env_kwargs={"horizon": 150.0},
        robustness=True,
        map_scenarios=("frigate-turns",),
        map_seeds=1,
        workers=0,
        progress=False,
        make_figures=False,
    )
    rows = {
        (s["agent"], s["axis"], s["level"]): s for s in res.summary if s["sweep"] == "robustness"
    }
    for agent in ("zd", "pid"):
        for axis in ("phi0", "both"):
            effort = [rows[agent, axis, e]["rudder_effort"]["mean"] for e in (-0.2, 0.0, 0.2)]
            assert effort[0] > 1.1 * effort[1] > 1.1 * 1.1 * effort[2], (agent, axis, effort)
    rmse = [rows["zd", "both", e]["rmse"]["mean"] for e in (-0.2, 0.0, 0.2)]
    assert rmse[0] > 1.2 * rmse[1] and rmse[2] > 1.2 * rmse[1], rmse


# ---- disturbances, draw by draw ----------------------------------------------------------------
# The statistics above cannot see a sign: the processes are symmetric. With the generator order
# the batch documents (a ship's generator is numpy's default_rng(seed); at a reset the wave
# filter's stationary velocity and position, then the wind's stationary value, then a chunk of
# 256 rows of four standard normals: wave input, wind, yaw sensor, yaw-rate sensor; row 0 at the
# reset, row k at step k), the disturbance of every interval follows exactly.
def single_ship_increments(steps: int, dt: float, seed: int, **overrides) -> np.ndarray:
    env = gym.make(
        "ShipCourse-v0", scenario="paper", dt=dt, horizon=(steps + 1) * dt, phi1=0.0, phi2=0.0,
        crash_yaw_rate=1e4, **overrides,
    )  # fmt: skip
    _, info = env.reset(seed=seed)
    rates = [info["yaw_rate_true"]]
    for _ in range(steps):
        rates.append(env.step(np.zeros(1, np.float32))[4]["yaw_rate_true"])
    return np.diff(rates) / dt


def test_wind_follows_its_exact_discretization_draw_by_draw():
    sigma, tc, dt, seed, steps = 3e-4, 2.0, 0.1, 11, 200
    got = single_ship_increments(steps, dt, seed, substeps=1, wind_std=sigma, wind_time_constant=tc)
    rng = np.random.default_rng(seed)
    b = sigma * rng.standard_normal()
    chunk = rng.standard_normal((256, 4))
    a = math.exp(-dt / tc)
    want = []
    for k in range(1, steps + 1):
        b = a * b + sigma * math.sqrt(1.0 - a * a) * chunk[k, 1]
        want.append(b)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12 * sigma)


def test_wave_filter_follows_its_exact_discretization_draw_by_draw():
    """``pos' = vel``, ``vel' = K u - w0^2 pos - 2 lambda w0 vel`` with the white noise held over
    each interval (``u`` of variance ``1/dt``, ``K = wave_std sqrt(4 lambda w0)``): integrated
    exactly (matrix exponential) and compared with the yaw rate's increments."""
    from scipy.linalg import expm

    std, w0, lam, dt, seed, steps = 3e-4, 0.8, 0.1, 0.01, 5, 200
    got = single_ship_increments(
        steps, dt, seed, substeps=1, wave_std=std, wave_omega=w0, wave_damping=lam
    )
    rng = np.random.default_rng(seed)
    vel = std * rng.standard_normal()
    pos = std / w0 * rng.standard_normal()
    chunk = rng.standard_normal((256, 4))
    gain = std * math.sqrt(4.0 * lam * w0) / math.sqrt(dt)
    # state (pos, vel, integral of vel) and a constant input: one augmented matrix exponential
    m = np.zeros((4, 4))
    m[0, 1], m[1, 0], m[1, 1], m[1, 3], m[2, 1] = 1.0, -(w0**2), -2.0 * lam * w0, 1.0, 1.0
    step = expm(m * dt)
    want = []
    for k in range(1, steps + 1):
        s = step @ np.array([pos, vel, 0.0, gain * chunk[k, 0]])
        pos, vel = s[0], s[1]
        want.append(s[2] / dt)
    # RK4 with one substep of w0 dt = 0.008: a truncation error ~(w0 dt)^5, far below 1e-7
    np.testing.assert_allclose(got, want, rtol=1e-7, atol=1e-9 * std)
