"""The env against the independent oracle (``tests/oracle.py``): plant, schedules, paths, gear.

The oracle is written from the documented formulas and drives the env only through
``gymnasium.make``, ``reset``, ``step`` and ``info``; it integrates the plant and the steering
gear with ``solve_ivp`` (DOP853, rtol 1e-11, every gear kink located by an event). Under a
prescribed command held over each control interval, the error measure is the largest
``|x_env - x_ref| / max_{s<=t} |x_ref(s)|`` over the episode, per state (yaw, yaw rate, rudder).

Each case's tolerance is about 10x the error measured here (``MEASURED``; reproduce with
``pytest tests/test_oracle.py -s``, which prints them). A wrong sign or coefficient anywhere in
the plant, a schedule, a path or the gear moves an error by orders of magnitude more.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest
from conftest import MUTATION
from oracle import (
    DEG,
    MARINER_K,
    MARINER_T,
    Plant,
    course_path,
    derivative,
    frigate,
    paper_phi0,
    paper_phi0_dot,
    relative_error,
    sine_path,
    slowdown_phi0,
    slowdown_phi0_dot,
)

import ship_course_env  # noqa: F401  (registers the env)


def env_run(scenario: str, actions: np.ndarray, **overrides) -> tuple[np.ndarray, list[dict]]:
    """Public API only: true states ``[yaw, yaw rate, rudder]`` at the control instants."""
    env = gym.make("ShipCourse-v0", scenario=scenario, **overrides)
    _obs, info = env.reset(seed=1)
    infos = [info]
    for a in actions:
        # float64 on purpose: the paper case uses commands below float32's range.
        _obs, _r, terminated, _truncated, info = env.step(np.array([a]))
        infos.append(info)
        assert not terminated, f"crashed at t = {info['t']}"
    states = np.array([[i["yaw_true"], i["yaw_rate_true"], i["rudder"]] for i in infos])
    return states, infos


def ship_command(n: int, dt: float) -> np.ndarray:
    """Saturates, reverses and rate-limits the gear: the hard case for the actuator."""
    t = np.arange(n) * dt
    return np.clip(0.8 * np.sin(0.05 * t) + 0.3 * np.sign(np.sin(0.013 * t)), -1, 1)


P0, P1, P2 = frigate(9.0)
FRIGATE = dict(
    dt=0.1,
    phi0=lambda t: P0,
    phi1=P1,
    phi2=P2,
    rudder_max=30 * DEG,
    rate_limit=5 * DEG,
    servo_tau=1.0,
)
MARINER_GAIN = MARINER_K / MARINER_T
MARINER = dict(
    dt=0.1,
    phi0=lambda t: slowdown_phi0(t, MARINER_GAIN),
    phi1=-1.0 / MARINER_T,
    phi2=0.0,
    rudder_max=35 * DEG,
    rate_limit=2.3 * DEG,
    servo_tau=1.0,
)
# The paper plant grows like exp(100 t): atol far below the 1e-45 rad states of the start.
PAPER = dict(dt=1e-3, phi0=paper_phi0, phi1=100.0, phi2=100.0, rudder_max=50.0, atol=1e-60)
# A 1.5e-45 rad rudder grows to a ~0.3 rad/s yaw rate in one second, into the cubic regime.
PAPER_COMMAND = 3e-47 * np.sin(7.0 * np.arange(1000) * 1e-3 + 1.0)
F75 = frigate(7.5)

# name: (scenario, env overrides, oracle plant, command, measured (yaw, rate, rudder) errors)
CASES = {
    "frigate-turns": ("frigate-turns", {}, FRIGATE, 4000, (1.2e-8, 2.6e-8, 1.7e-14)),
    "frigate rate mode": (
        "frigate-turns",
        {"action_mode": "rate"},
        {**FRIGATE, "rate_mode": True, "rate_scale": 5 * DEG},
        4000,
        (2.7e-8, 6.3e-8, 4.6e-13),
    ),
    "frigate model error (0.2, -0.3, 0.5)": (
        "frigate-turns",
        {"model_error": (0.2, -0.3, 0.5)},
        {**FRIGATE, "model_error": (0.2, -0.3, 0.5)},
        4000,
        (1.2e-8, 2.6e-8, 1.7e-14),
    ),
    "frigate at 7.5 m/s": (
        "frigate-turns",
        {"speed": 7.5},
        {**FRIGATE, "phi0": lambda t: F75[0], "phi1": F75[1], "phi2": F75[2]},
        4000,
        (1.2e-8, 2.6e-8, 1.7e-14),
    ),
    # Without a servo the rudder angle itself has a kink inside an RK4 substep (it is only C0
    # there), so the env's integrator drops to a lower order: 1.5e-5, documented in dynamics.md.
    "frigate, rate-limited gear without servo": (
        "frigate-turns",
        {"servo_time_constant": 0.0},
        {**FRIGATE, "servo_tau": 0.0},
        4000,
        (1.5e-5, 1.6e-5, 2.8e-14),
    ),
    "frigate, ideal gear": (
        "frigate-turns",
        {"servo_time_constant": 0.0, "rudder_rate_max": math.inf},
        {**FRIGATE, "servo_tau": 0.0, "rate_limit": math.inf},
        4000,
        (1.4e-12, 1.2e-13, 1e-16),
    ),
    "mariner-slowdown without wind": (
        "mariner-slowdown",
        {"wind_std": 0.0},
        MARINER,
        6000,
        (7.0e-11, 7.3e-10, 2.6e-13),
    ),
    "paper, first second": ("paper", {}, PAPER, None, (8.6e-9, 9.1e-9, 1e-16)),
}
# The paper plant with a model error on one coefficient: (phi_k, error, measured errors).
for _k, _e, _measured in (
    (0, 0.1, (8.7e-9, 9.3e-9, 1e-16)),
    (1, -0.1, (4.9e-9, 4.9e-9, 1e-16)),
    (2, 0.3, (8.7e-9, 9.4e-9, 1e-16)),
):
    _error = tuple(_e if j == _k else 0.0 for j in range(3))
    CASES[f"paper, phi{_k} error {_e}"] = (
        "paper",
        {"model_error": _error},
        {**PAPER, "model_error": _error},
        None,
        _measured,
    )
FACTOR = 10.0  # tolerance = FACTOR x measured
STEPS = {"frigate-turns": 4000, "mariner-slowdown": 6000}  # horizon / dt (400 s, 600 s at 0.1 s)


# Mutation runs execute the env as plain Python: they shorten the episodes to 600 steps (on the
# ships: the first course change, the gear saturating and reversing).
SHORT = 600 if MUTATION else 0


def _command(n: int | None, dt: float) -> np.ndarray:
    if n is None:
        return PAPER_COMMAND[:SHORT] if SHORT else PAPER_COMMAND
    return ship_command(min(n, SHORT) if SHORT else n, dt)


@pytest.mark.parametrize(
    "name",
    # The ships' cases integrate hundreds of seconds with the reference solver: slow.
    [n if CASES[n][0] == "paper" else pytest.param(n, marks=pytest.mark.slow) for n in CASES],
)
def test_env_matches_oracle(name: str) -> None:
    scenario, overrides, plant_kw, n, measured = CASES[name]
    command = _command(n, plant_kw["dt"])
    states, _ = env_run(scenario, command, **overrides)
    ref = Plant(**plant_kw).run(states[0], command)
    assert ref.shape == states.shape
    err = relative_error(states, ref)
    print(f"{name}: relative error (yaw, yaw rate, rudder) = {err}")
    tolerance = FACTOR * np.asarray(measured)
    assert np.all(err < tolerance), f"{name}: error {err} above {tolerance}"
    if scenario == "paper" and not overrides and not SHORT:
        assert abs(ref[-1, 1]) > 0.3  # the cubic term phi2 x2^3 mattered by the end


@pytest.mark.parametrize("component", [0, 1, 2])
def test_model_error_reaches_the_coefficient_it_names(component: int) -> None:
    """``model_error`` with one nonzero entry scales exactly that coefficient of the plant."""
    error = [0.0, 0.0, 0.0]
    error[component] = (-0.1, -0.1, -0.3)[component]  # > 0 on phi1 would escape in 1 s
    states, infos = env_run("paper", PAPER_COMMAND, model_error=tuple(error))
    errors = []
    for named in range(3):
        guess = [0.0, 0.0, 0.0]
        guess[named] = error[component]
        ref = Plant(**{**PAPER, "model_error": tuple(guess)}).run(states[0], PAPER_COMMAND)
        errors.append(relative_error(states[:, :2], ref[:, :2]).max())
    print(f"model error on phi{component}: oracle with it on phi0, phi1, phi2: {errors}")
    assert errors[component] < 1e-7
    assert all(errors[k] > 1e-3 for k in range(3) if k != component)
    # info reports the nominal coefficients and, for phi1 and phi2, what the plant used.
    last = infos[-1]
    assert last["phi1"] == 100.0 and last["phi2"] == 100.0
    assert last["plant_phi1"] == pytest.approx(100.0 * (1 + error[1]), rel=1e-15)
    assert last["plant_phi2"] == pytest.approx(100.0 * (1 + error[2]), rel=1e-15)


def test_model_error_changes_the_trajectory_beyond_tolerance() -> None:
    """The oracle without the error is far outside the tolerance: the comparison can fail."""
    states, _ = env_run("paper", PAPER_COMMAND, model_error=(0.0, 0.0, 0.3))
    ref = Plant(**PAPER).run(states[0], PAPER_COMMAND)
    assert relative_error(states[:, :2], ref[:, :2]).max() > 1e-3


def _paths(infos: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    t = np.array([i["t"] for i in infos])
    keys = ("yaw_ref", "yaw_ref_dot", "yaw_ref_ddot", "yaw_ref_dddot")
    return t, np.array([[i[k] for k in keys] for i in infos])


@pytest.mark.parametrize(
    "scenario, times, headings, omega",
    [
        ("frigate-turns", (10.0, 110.0, 210.0, 310.0), (20 * DEG, -20 * DEG, 10 * DEG, 0.0), 0.1),
        ("mariner-slowdown", (20.0, 200.0, 420.0), (15 * DEG, 0.0, 5 * DEG), 0.05),
    ],
)
def test_course_change_path_matches_the_reference_model_ode(scenario, times, headings, omega):
    """``y_d`` and three derivatives against the ``w^3/(s+w)^3`` filter integrated as an ODE."""
    _, infos = env_run(scenario, np.zeros(STEPS[scenario]), wind_std=0.0)
    t, env_path = _paths(infos)
    ref = course_path(times, headings, omega, t)
    err = np.abs(env_path - ref).max(axis=0) / np.abs(ref).max(axis=0)
    print(f"{scenario} path: relative error (y_d, y_d', y_d'', y_d''') = {err}")
    # measured 2.9e-13 to 6.9e-12 (the ODE's own rtol is 1e-13)
    assert np.all(err < 1e-10), err


def test_paper_path_and_schedule() -> None:
    _, infos = env_run("paper", PAPER_COMMAND)
    t, env_path = _paths(infos)
    ref = np.array([sine_path(x) for x in t])
    np.testing.assert_allclose(env_path, ref, rtol=0, atol=1e-13)  # measured: exact
    phi0 = np.array([i["phi0"] for i in infos])
    phi0_dot = np.array([i["phi0_dot"] for i in infos])
    np.testing.assert_allclose(phi0, [paper_phi0(x) for x in t], rtol=1e-13)  # exact
    np.testing.assert_allclose(phi0_dot, [paper_phi0_dot(x) for x in t], rtol=0, atol=1e-10)
    # the oracle's own derivatives against finite differences (measured 3.8e-12 of 1000)
    fd = np.array([derivative(paper_phi0, x) for x in t[::50]])
    np.testing.assert_allclose(phi0_dot[::50], fd, rtol=0, atol=1e-7)
    fd3 = np.array([derivative(lambda s: sine_path(s)[2], x) for x in t[::50]])
    np.testing.assert_allclose(env_path[::50, 3], fd3, rtol=0, atol=1e-8)


def test_slowdown_schedule() -> None:
    _, infos = env_run("mariner-slowdown", np.zeros(STEPS["mariner-slowdown"]), wind_std=0.0)
    t = np.array([i["t"] for i in infos])
    phi0 = np.array([i["phi0"] for i in infos])
    phi0_dot = np.array([i["phi0_dot"] for i in infos])
    ref = np.array([slowdown_phi0(x, MARINER_GAIN) for x in t])
    ref_dot = np.array([slowdown_phi0_dot(x, MARINER_GAIN) for x in t])
    np.testing.assert_allclose(phi0, ref, rtol=1e-12, atol=0)  # measured 6e-18 of phi0(0)
    np.testing.assert_allclose(phi0_dot, ref_dot, rtol=1e-12, atol=1e-20)
    assert phi0[-1] == pytest.approx(MARINER_GAIN / 100.0, rel=1e-12)  # phi0 falls 100-fold
    inner = (t > 61.0) & (t < 359.0)
    fd = np.array([derivative(lambda s: slowdown_phi0(s, MARINER_GAIN), x, 1e-3) for x in t[inner]])
    np.testing.assert_allclose(ref_dot[inner], fd, rtol=1e-6, atol=0)


def test_ship_coefficients_in_info() -> None:
    """``info`` reports the Norrbin frigate's ``(K/T, -1/T, -n3/T)`` at the chosen speed."""
    for speed in (6.0, 7.5, 9.0, 12.0):
        env = gym.make("ShipCourse-v0", scenario="frigate-turns", speed=speed)
        _, info = env.reset(seed=0)
        expected = frigate(speed)
        got = (info["phi0"], info["phi1"], info["phi2"])
        np.testing.assert_allclose(got, expected, rtol=1e-14)
