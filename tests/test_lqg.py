"""The LQG autopilot against its equations: the Riccati solutions, the wave model, the discretization,
and what wave filtering is for (the rudder does not follow the waves)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.linalg import expm

from agents import make_agent
from agents.lqg import dare, filter_model, kalman_gain, lqr_gain, van_loan, zoh
from ship_course_env.env import ShipCourseEnv
from ship_course_env.rollout import rollout, rollout_batch
from ship_course_env.vector_env import ShipCourseVectorEnv


def _lqr_plant(a: float, servo: float) -> tuple[np.ndarray, np.ndarray]:
    # Written again from the docstring: z' = e, e'' = a e' + v, v' = (w - v) / T_s.
    if servo > 0:
        A = np.array([[0, 1, 0, 0], [0, 0, 1, 0], [0, 0, a, 1], [0, 0, 0, -1 / servo]], float)
        return A, np.array([[0], [0], [0], [1 / servo]], float)
    return np.array([[0, 1, 0], [0, 0, 1], [0, 0, a]], float), np.array([[0], [0], [1.0]])


@pytest.mark.parametrize("a, servo, dt", [(-1 / 27, 1.0, 0.1), (100.0, 0.0, 0.001)])
def test_lqr_gain_solves_the_riccati_equation_and_stabilizes(a, servo, dt):
    wn, ratio = 0.3 if servo else 30.0, 0.1
    K = lqr_gain(a, dt, servo, wn, ratio)
    A, B = _lqr_plant(a, servo)
    Ad, Bd = zoh(A, B, dt)
    k = K[: A.shape[0]][None, :]
    Q = np.diag([(ratio * wn) ** 2, 1.0] + [0.0] * (A.shape[0] - 2))
    R = wn**-4
    P = dare(Ad, Bd, Q, np.array([[R]]))
    residual = Ad.T @ P @ Ad - P + Q - Ad.T @ P @ Bd @ k
    assert np.max(np.abs(residual)) <= 1e-8 * np.max(np.abs(P))
    assert np.max(np.abs(np.linalg.eigvals(Ad - Bd @ k))) < 1.0


def test_lqr_bandwidth_is_wn_for_the_double_integrator():
    # e'' = v with cost e^2 + wn^-4 v^2: the closed-loop pair at wn with damping 1/sqrt(2)
    # (a small integral weight barely moves it).
    wn, dt = 0.5, 1e-3
    A, B = _lqr_plant(0.0, 0.0)
    Ad, Bd = zoh(A, B, dt)
    K = lqr_gain(0.0, dt, 0.0, wn, 1e-3)[:3][None, :]
    poles = np.log(np.linalg.eigvals(Ad - Bd @ K).astype(complex)) / dt
    pair = poles[np.abs(poles.imag) > 1e-6]
    assert np.allclose(np.abs(pair), wn, rtol=1e-2)
    assert np.allclose(-pair.real / np.abs(pair), 1 / math.sqrt(2), rtol=1e-2)


def test_dare_doubling_fallback_matches_scipy(monkeypatch):
    rng = np.random.default_rng(3)
    A, B = 0.6 * rng.standard_normal((4, 4)), rng.standard_normal((4, 1))
    Q, R = np.eye(4), np.eye(1)
    expected = dare(A, B, Q, R)

    def refuse(*args):
        raise np.linalg.LinAlgError("refused")

    monkeypatch.setattr("scipy.linalg.solve_discrete_are", refuse)
    assert np.allclose(dare(A, B, Q, R), expected, rtol=1e-10, atol=1e-12)


def _transfer(A, B, C, s):
    return (C @ np.linalg.solve(s * np.eye(A.shape[0]) - A, B)).item()


def test_filter_model_has_fossens_wave_spectrum_and_the_ship_response():
    phi1, w0, lam, kw = -1 / 27, 0.8, 0.1, 2e-4
    A, B, H = filter_model(phi1, (w0, lam, kw))
    noise = np.zeros((6, 1))
    noise[5, 0] = kw
    w_out = np.zeros((1, 6))
    w_out[0, 5] = 1.0
    for s in (0.3j, 0.8j, 2.0j, 0.1 + 0.5j):
        # The white noise drives w' (gain K_w): w / noise = K_w s / (s^2 + 2 lambda w0 s + w0^2).
        expected = kw * s / (s * s + 2 * lam * w0 * s + w0 * w0)
        assert np.isclose(_transfer(A, noise, w_out, s), expected, rtol=1e-12)
        # The measured yaw rate's wave part is the ship's response to w: 1 / (s - phi1).
        rate = H[1:2]
        assert np.isclose(_transfer(A, noise, rate, s), expected / (s - phi1), rtol=1e-12)
        # The rudder's acceleration reaches the heading through 1 / (s (s - phi1)).
        assert np.isclose(_transfer(A, B, H[0:1], s), 1 / (s * (s - phi1)), rtol=1e-12)


def test_van_loan_discretization_is_the_covariance_integral():
    A, _, _ = filter_model(-0.05, (0.8, 0.1, 1e-3))
    Qc = np.diag([0.0, 1e-6, 1e-8, 0.0, 0.0, 1e-6])
    dt = 0.1
    Ad, Qd = van_loan(A, Qc, dt)
    from scipy.integrate import quad_vec  # here, not at collection (0.6 s)

    integral, _ = quad_vec(lambda s: expm(A * s) @ Qc @ expm(A * s).T, 0.0, dt, epsabs=1e-20)
    assert np.allclose(Ad, expm(A * dt), rtol=1e-12, atol=1e-15)
    assert np.allclose(Qd, integral, rtol=1e-8, atol=1e-20)


def test_kalman_gain_is_the_steady_state_of_the_filter():
    phi1, dt = -1 / 27, 0.1
    sensor = (3.5e-3, 3.5e-4)
    Ad, Bd, L = kalman_gain(phi1, dt, (0.8, 0.1, 3e-4 * math.sqrt(0.32)), 3e-4, 1e-5, sensor)
    A, B, H = filter_model(phi1, (0.8, 0.1, 0.0))
    R = np.diag(np.square(sensor))
    # One more filter cycle from the steady-state covariance returns it.
    Qc = np.zeros((6, 6))
    Qc[1, 1], Qc[2, 2], Qc[5, 5] = 1e-10, 2 * 9e-8 / 100.0, (3e-4 * math.sqrt(0.32)) ** 2
    _, Qd = van_loan(A, Qc, dt)
    P = dare(Ad.T, H.T, Qd, R)
    P_post = (np.eye(6) - L @ H) @ P
    assert np.allclose(Ad @ P_post @ Ad.T + Qd, P, rtol=1e-7, atol=1e-18)
    assert np.allclose(Bd, zoh(A, B, dt)[1].ravel())


def test_wave_filter_keeps_the_rudder_off_the_waves():
    """The point of wave filtering: on frigate-waves the rudder moves several times less with the
    filter than without it, at a similar tracking error."""
    results = {}
    for flag in (True, False):
        env = ShipCourseVectorEnv(num_envs=2, scenario="frigate-waves")
        runs = rollout_batch(env, make_agent(f"lqg:wave_filter={flag}", env), [10000, 10001])
        metrics = [r.metrics() for r in runs]
        results[flag] = (
            np.mean([m["rudder_activity"] for m in metrics]),
            np.mean([m["rmse"] for m in metrics]),
        )
    (act_on, rmse_on), (act_off, rmse_off) = results[True], results[False]
    assert act_on < 0.5 * act_off
    assert rmse_on < 1.5 * rmse_off


def test_exact_model_tracks_the_frigate_turns():
    env = ShipCourseEnv("frigate-turns")
    run = rollout(env, make_agent("lqg", env), seed=10000)
    assert not run.crashed and run.metrics()["rmse"] < 1e-4


def test_batch_equals_single_envs():
    seeds = [10000, 10001]
    venv = ShipCourseVectorEnv(num_envs=2, scenario="frigate-waves-random")
    batch = rollout_batch(venv, make_agent("lqg", venv), seeds)
    for seed, run in zip(seeds, batch):
        env = ShipCourseEnv("frigate-waves-random")
        single = rollout(env, make_agent("lqg", env), seed=seed)
        assert np.array_equal(single.action.ravel(), run.action.ravel())


@pytest.mark.parametrize(
    "spec, field",
    [("lqg:wn=0", "wn"), ("lqg:integral_ratio=-1", "integral_ratio"),
     ("lqg:wave_filter=3", "wave_filter"), ("lqg:error_limit=-1", "error_limit")],
)  # fmt: skip
def test_bad_parameters_name_the_field(spec, field):
    with pytest.raises(ValueError, match=field):
        make_agent(spec, ShipCourseEnv("frigate-waves"))
