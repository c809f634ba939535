"""The MPC autopilot against its equations: the prediction model, the steering gear's inverse, the
voyage plan it reads, and tracking where exact tracking is possible."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from agents import make_agent
from agents.mpc import _ship_matrices, command_for, knot_steps, predict, voyage_plan
from ship_course_env.dynamics import rudder_at
from ship_course_env.env import ShipCourseEnv
from ship_course_env.rollout import rollout
from ship_course_env.schedules import CONSTANT
from ship_course_env.vector_env import ShipCourseVectorEnv


@pytest.mark.parametrize("a, h", [(-1 / 27, 0.1), (100.0, 1e-3), (0.0, 0.1), (-1e-7, 0.1)])
def test_ship_matrices_are_the_first_order_hold_discretization(a, h):
    # Van Loan's block matrix for an input linear over the step: [A B 0; 0 0 1/h; 0 0 0].
    A = np.array([[0.0, 1.0], [0.0, a]])
    M = np.zeros((4, 4))
    M[:2, :2], M[1, 2], M[2, 3] = A, 1.0, 1.0 / h
    E = expm(M * h)
    Ad, Gamma1, Gamma2 = E[:2, :2], E[:2, 2], E[:2, 3]  # u(s) = u0 + (u1 - u0) s / h
    A_mine, B0, B1 = _ship_matrices(a, h)
    assert np.allclose(A_mine, Ad, rtol=1e-9, atol=1e-15)
    assert np.allclose(B0 + B1, Gamma1, rtol=1e-7, atol=1e-16)  # held input
    assert np.allclose(B1, Gamma2, rtol=1e-7, atol=1e-16)  # the end value's weight


@pytest.mark.parametrize("mu0, target", [(0.0, 0.005), (0.1, 0.1 - 0.008), (0.5, 0.5), (0.0, 0.0)])
def test_command_for_inverts_the_steering_gear(mu0, target):
    dt, mu_max, servo, rate = 0.1, np.radians(30), 1.0, np.radians(5)
    u = command_for(target, mu0, dt, mu_max, servo, rate)
    assert abs(rudder_at(dt, mu0, u, mu_max, servo, rate, False) - target) < 1e-12


@pytest.mark.parametrize("servo", [1.0, 0.0])
def test_command_for_takes_the_least_command_that_goes_as_far_as_the_rudder_can(servo):
    """Past the reachable extreme every command beyond an edge gives the same rudder: the edge is
    returned (with the servo, the ramp then lasts exactly the step: gap = rate (servo + dt); the
    rudder leaves the extreme only to second order below it, hence the looser tolerance)."""
    dt, mu_max, rate = 0.1, np.radians(30), np.radians(5)
    for target, mu0 in ((0.1, 0.0), (-0.1, 0.0), (0.2, 0.1), (-0.2, -0.05)):
        u = command_for(target, mu0, dt, mu_max, servo, rate)
        sign = np.sign(target - mu0)
        farthest = rudder_at(dt, mu0, sign * mu_max, mu_max, servo, rate, False)
        assert farthest == pytest.approx(mu0 + sign * rate * dt, abs=1e-15)
        assert rudder_at(dt, mu0, u, mu_max, servo, rate, False) == pytest.approx(
            farthest, abs=1e-15
        )
        assert u == pytest.approx(mu0 + sign * rate * (servo + dt), abs=1e-7 if servo else 1e-15)
        # A command 1e-5 short of the edge stops short of the extreme.
        short = rudder_at(dt, mu0, u - sign * 1e-5, mu_max, servo, rate, False)
        assert abs(short - mu0) < abs(farthest - mu0)


def test_command_for_a_target_one_ulp_off_the_extreme_gives_the_same_command():
    # The QP's rate constraint, when active, puts the target on the extreme up to rounding.
    dt, mu_max, servo, rate, mu0 = 0.1, np.radians(30), 0.0, np.radians(5), 0.02
    extreme = rudder_at(dt, mu0, -mu_max, mu_max, servo, rate, False)
    commands = {command_for(t, mu0, dt, mu_max, servo, rate)
                for t in (np.nextafter(extreme, 1.0), extreme, np.nextafter(extreme, -1.0))}  # fmt: skip
    assert len(commands) == 1
    assert commands.pop() == pytest.approx(extreme, abs=1e-15)


def test_prediction_is_affine_in_the_knots_and_matches_the_ode():
    """free + S delta is the heading of psi' = r, r' = a r + phi0 delta(t) with the rudder linear
    between the knots (no drift offset: phi2 = 0, no bias)."""
    a, phi0, dt, mu0 = -1 / 27, 0.18 / 27, 0.1, 0.02
    knots = knot_steps(50, 8)
    n = knots.shape[0]
    free, S, ref = np.zeros(knots[-1]), np.zeros((knots[-1], n)), np.zeros(knots[-1])
    par = np.array([phi0, 0.0, 0.0, 0.0])
    ref_par = np.zeros(18)
    ref_par[0] = 0.1
    x0 = np.array([0.01, -0.002])
    predict(x0, mu0, 0.0, dt, knots[-1], knots, False, a, a, 0.0, 0.0, 1, ref_par, CONSTANT,
            par, free, S, ref)  # fmt: skip
    delta = np.random.default_rng(0).uniform(-0.3, 0.3, n)
    times = np.concatenate([[0.0], knots * dt])
    values = np.concatenate([[mu0], delta])

    def rhs(t, x):
        return [x[1], a * x[1] + phi0 * np.interp(t, times, values)]

    grid = np.arange(1, knots[-1] + 1) * dt
    sol = solve_ivp(rhs, (0, grid[-1]), x0, t_eval=grid, rtol=1e-12, atol=1e-14, max_step=dt / 4)
    assert np.allclose(free + S @ delta, sol.y[0], rtol=1e-8, atol=1e-11)


def test_voyage_plan_is_the_announced_reference_and_speed_plan():
    venv = ShipCourseVectorEnv(num_envs=2, scenario="mariner-slowdown-random")
    venv.reset(seed=[10000, 10001], options={"model_error": (0.2, 0.2, 0.2)})
    for (rk, rp, pk, pp), episode in zip(voyage_plan(venv), venv.episode_scenarios):
        assert rk == episode.path().kind and np.array_equal(rp, episode.path().params())
        # The nominal schedule: the model error is not in it.
        assert pk == episode.plant()[0].kind and np.array_equal(pp, episode.plant()[0].params())


def test_tracks_a_course_change_where_exact_tracking_is_possible():
    env = ShipCourseEnv("frigate-turns", horizon=60.0)
    run = rollout(env, make_agent("mpc", env), seed=10000)
    assert not run.crashed and run.metrics()["rmse"] < 1e-4


@pytest.mark.parametrize(
    "spec, field",
    [("mpc:horizon=-1", "horizon"), ("mpc:knots=0", "knots"), ("mpc:move_weight=-1", "move")],
)
def test_bad_parameters_name_the_field(spec, field):
    with pytest.raises(ValueError, match=field):
        make_agent(spec, ShipCourseEnv("frigate-turns"))
