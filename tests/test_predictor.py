"""The delay predictor (agents/predictor.py): its equations, the delay identification, the agent."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ship_course_env  # noqa: F401  (registers ShipCourse-v0)
from agents import make_agent
from agents.base import ScenarioNotSupported
from agents.predictor import DelayPredictor, identify, predict_rows
from agents.residual import ResidualBaseAgent, ResidualLaw
from ship_course_env.contracts import INFO_COLUMN, N_INFO
from ship_course_env.rollout import rollout_batch

C = INFO_COLUMN
SEEDS = [10_000, 10_001, 10_002]


def _row(**values: float) -> np.ndarray:
    row = np.zeros(N_INFO)
    for key, v in values.items():
        row[C[key]] = v
    return row


def test_prediction_integrates_the_norrbin_model_over_the_commands_in_flight():
    """P = x(t + d dt) of x1' = x2, x2' = phi0(t) u + phi1 x2 + phi2 x2^3 with phi0 linear in t
    and the d commands held one interval each (oldest first), against scipy's solve_ivp."""
    dt, d = 1e-3, 5
    row = _row(yaw=0.05, yaw_rate=0.3, phi0=800.0, phi0_dot=-900.0, phi1=100.0, phi2=100.0,
               rudder_max=50.0, yaw_ref=0.2, yaw_ref_dot=0.5, yaw_ref_ddot=-0.4,
               yaw_ref_dddot=0.7)  # fmt: skip
    commands = np.array([0.01, -0.02, 0.005, -0.001, 0.003])  # u_{k-5} .. u_{k-1}
    hist = np.zeros((1, 11))
    hist[0, :d] = commands[::-1]  # newest first
    out = np.zeros((1, N_INFO))
    predict_rows(row[None], hist, np.array([d]), dt, 10, out)

    def rhs(t, x, u):
        return [x[1], (800.0 - 900.0 * t) * u + 100.0 * x[1] + 100.0 * x[1] ** 3]

    x = np.array([0.05, 0.3])
    for j in range(d):  # one solve per interval: the input jumps at the interval ends
        span = (j * dt, (j + 1) * dt)
        x = solve_ivp(rhs, span, x, args=(commands[j] * 50.0,), rtol=1e-12, atol=1e-14).y[:, -1]
    np.testing.assert_allclose(out[0, [C["yaw"], C["yaw_rate"]]], x, rtol=2e-7)
    h = d * dt  # the reference and phi0 moved h ahead (Taylor; exact for a cubic)
    np.testing.assert_allclose(out[0, C["yaw_ref"]], 0.2 + 0.5 * h - 0.2 * h**2 + 0.7 * h**3 / 6)
    np.testing.assert_allclose(out[0, C["yaw_ref_dot"]], 0.5 - 0.4 * h + 0.35 * h**2)
    np.testing.assert_allclose(out[0, C["yaw_ref_ddot"]], -0.4 + 0.7 * h)
    np.testing.assert_allclose(out[0, C["phi0"]], 800.0 - 900.0 * h)
    zero = np.zeros((1, N_INFO))
    predict_rows(row[None], hist, np.array([0]), dt, 4, zero)
    np.testing.assert_array_equal(zero[0], row)  # d = 0: the measured row


def test_identification_keeps_the_delays_the_applied_rudder_allows():
    """Delay d is consistent when the applied rudder equals the command of d intervals before;
    the estimate is the smallest consistent delay, and identification restarts when none is."""
    rng = np.random.default_rng(1)
    commands = np.float32(rng.uniform(-1, 1, 40)).astype(np.float64)
    for true in (0, 3, 5):
        hist, cand, est = np.zeros((1, 11)), np.ones((1, 11), dtype=bool), np.zeros(1, np.int64)
        for k in range(len(commands)):
            applied = commands[k - 1 - true] if k - 1 - true >= 0 else 0.0
            identify(np.array([applied * 50.0]), np.array([50.0]), hist, cand, est)
            if k == 1:
                assert est[0] == (0 if true == 0 else 1)  # a zero rudder after u_0: d >= 1
            hist[0, 1:] = hist[0, :-1]
            hist[0, 0] = commands[k]
        assert est[0] == true and cand[0].sum() == 1
    # a rudder no candidate explains (the delay changed): restart from what this step allows
    hist[0, :] = 0.0
    hist[0, 7] = 0.25
    identify(np.array([0.25 * 50.0]), np.array([50.0]), hist, cand, est)
    assert est[0] == 7 and cand[0].sum() == 1


@pytest.mark.parametrize("gamma", [20.0, 50.0])
def test_without_a_delay_the_predictor_is_zd_bit_for_bit(gamma):
    runs = []
    for spec in (f"predictor:gamma={gamma},error_limit=0", f"zd:gamma={gamma}"):
        env = gym.make_vec("ShipCourse-v0", num_envs=3, scenario="paper-random", horizon=2.0)
        runs.append(rollout_batch(env, make_agent(spec, env), SEEDS))
    for ours, zd in zip(*runs):
        assert ours.steps == zd.steps == 2000
        np.testing.assert_array_equal(ours.rudder, zd.rudder)


def test_it_identifies_the_delay_and_compensates_it():
    """At 5 ms the predictor finds the delay and tracks as ZD does without one (within 30 %);
    ZD at the same gain crashes."""
    out = {}
    for spec, delay in (("predictor:gamma=50,error_limit=0", 0.005), ("zd:gamma=50", 0.005),
                        ("zd:gamma=50", 0.0)):  # fmt: skip
        env = gym.make_vec("ShipCourse-v0", num_envs=3, scenario="paper-random", horizon=3.0)
        agent = make_agent(spec, env)
        trajs = rollout_batch(env, agent, SEEDS, options={"action_delay": delay})
        out[spec, delay] = [t.metrics() for t in trajs]
        if spec.startswith("predictor"):
            np.testing.assert_array_equal(agent.delay_estimate, [5, 5, 5])
    assert all(m["crashed"] for m in out["zd:gamma=50", 0.005])
    for ours, free in zip(out["predictor:gamma=50,error_limit=0", 0.005], out["zd:gamma=50", 0.0]):
        assert not ours["crashed"] and ours["rmse"] < 1.3 * free["rmse"]


def test_an_assumed_delay_and_the_residual_base_run_the_same_law():
    """``delay=S`` fixes the delay (no identification); ResidualBaseAgent of a law with
    predict_steps is the registered row its base_spec names."""
    law = ResidualLaw(gamma=250.0, error_limit=0.004, predict_steps=10)
    assert law.base_spec == "predictor:gamma=250,error_limit=0.004,max_steps=10"
    runs, agents = [], []
    for build in (
        lambda env: make_agent(law.base_spec, env),
        lambda env: ResidualBaseAgent(env, law),
        lambda env: make_agent("predictor:delay=0.002", env),  # the defaults: gain 250, 4 mrad
    ):
        env = gym.make_vec("ShipCourse-v0", num_envs=3, scenario="paper-random", horizon=0.5)
        agents.append(build(env))
        runs.append(rollout_batch(env, agents[-1], SEEDS, options={"action_delay": 0.002}))
    assert agents[2].predictor.est.tolist() == [2, 2, 2] == agents[0].delay_estimate.tolist()
    for a, b, fixed in zip(*runs):
        np.testing.assert_array_equal(a.rudder, b.rudder)
        # identification needs d + 1 steps; the assumed delay is right from the first
        assert not (a.crashed or fixed.crashed)
        assert abs(a.metrics()["rmse"] / fixed.metrics()["rmse"] - 1.0) < 0.05


def test_bad_parameters_and_plants_raise_naming_the_field():
    env = gym.make("ShipCourse-v0", scenario="paper")
    with pytest.raises(ValueError, match="delay"):
        make_agent("predictor:delay=0.0015", env)
    with pytest.raises(ValueError, match="max_steps"):
        make_agent("predictor:max_steps=-1", env)
    with pytest.raises(ValueError, match="gamma"):
        make_agent("predictor:gamma=0", env)
    with pytest.raises(ScenarioNotSupported, match="steering gear"):
        make_agent("predictor", gym.make("ShipCourse-v0", scenario="frigate-turns"))
    with pytest.raises(ValueError, match="predict_steps"):
        ResidualLaw(predict_steps=-2)
    with pytest.raises(ValueError, match="substeps"):
        DelayPredictor(1, 1e-3, substeps=0)


def test_training_env_and_agent_read_the_same_predicted_rows():
    """ppo-delay: with a 3 ms delay the training env and the agent build the same stacked
    features (from rows predicted across the identified delay) and step the same episode."""
    from conftest import replay_residual_agent

    law = ResidualLaw(gamma=50.0, authority=50.0, hold=5, stack=2, predict_steps=10)
    _, agent, train_env, info = replay_residual_agent("ppo-delay", law, 6, 0.2, action_delay=0.003)
    assert agent._predictor.est[0] == train_env._predictor.est[0] == 3
    np.testing.assert_allclose(train_env.venv.batch.info[0, C["yaw"]], info["yaw"], rtol=1e-6)
    train_env.close()


@pytest.mark.slow
def test_shipped_delay_learner_runs_over_the_predictor_row():
    """models/ppo_delay-paper: its base row is the predictor, and it identifies a 5 ms delay
    and tracks through it (ZD at gain 250 crashes there)."""
    from agents.residual import policy_base_spec

    assert policy_base_spec("ppo-delay", "paper-random") == (
        "predictor:gamma=250,error_limit=0.004,max_steps=10"
    )
    env = gym.make_vec("ShipCourse-v0", num_envs=2, scenario="paper-random", horizon=0.5)
    agent = make_agent("ppo-delay", env)
    trajs = rollout_batch(env, agent, SEEDS[:2], options={"action_delay": 0.005})
    assert agent._predictor.est.tolist() == [5, 5]
    assert not any(t.metrics()["crashed"] for t in trajs)
