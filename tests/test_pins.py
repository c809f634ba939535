"""Regression pins: every registered agent on the canonical episodes, against tests/data/pins.json.

REGRESSION PINS, not truths: they record what the code did when they were generated. A change
meant to move a number (the reward, a controller, a shipped policy) regenerates them with

    python tests/make_pins.py

and the diff of ``tests/data/pins.json`` goes into the same commit, read like any other change.
A change not meant to move them must leave them alone: this test then catches a policy loaded
for the wrong scenario, a reward term changed by mistake, a controller law off by a sign.

Per agent and canonical scenario (seed 10000): crashed or not, the step count, the crash time,
the return and the RMSE within the pin's stated ``tolerance``: 10x what a 1e-12 rad change of
the initial heading moves them, at least 1e-9 s and a relative 1e-6 (the runs are deterministic;
the tolerance only absorbs rounding, e.g. fused multiply-adds on another CPU). An agent that has
no shipped policy for a scenario is pinned as skipped, with the reason.
"""

from __future__ import annotations

import json

import pytest
from make_pins import PINS, SCENARIOS, pin

import agents

DOC = json.loads(PINS.read_text())
PINNED = sorted((a, s) for a, per in DOC["pins"].items() for s in per)
LEARNED = {"ppo", "sac"}
#: Pins that take seconds, marked slow: a learned policy's forward pass or a QP every step, and
#: every agent on the paper case (40,000 steps of 1 ms).
SLOW = LEARNED | {"mpc"}
SLOW_SCENARIOS = {"paper"}


def test_every_agent_and_scenario_is_pinned():
    """A new agent (or a new canonical scenario) needs a pin: regenerate the file."""
    assert set(DOC["pins"]) == set(agents.list_agents())
    for name, per in DOC["pins"].items():
        assert set(per) == set(SCENARIOS), name


def test_every_shipped_policy_is_pinned_as_an_episode():
    from agents.learned import shipped_policies

    for algo, scenarios in shipped_policies().items():
        for scenario in set(scenarios) & set(SCENARIOS):
            assert "skipped" not in DOC["pins"][algo][scenario], (algo, scenario)


@pytest.mark.parametrize(
    "agent, scenario",
    [
        pytest.param(a, s, marks=pytest.mark.slow) if a in SLOW or s in SLOW_SCENARIOS else (a, s)
        for a, s in PINNED
    ],
)
def test_canonical_episode_matches_its_pin(agent, scenario):
    expected = DOC["pins"][agent][scenario]
    got = pin(agent, scenario, tolerance=False)
    if "skipped" in expected:
        assert "skipped" in got, f"{agent} on {scenario} now runs: regenerate the pins"
        return
    assert "skipped" not in got, got.get("skipped")
    tol = expected["tolerance"]
    assert got["crashed"] == expected["crashed"]
    assert abs(got["steps"] - expected["steps"]) <= tol["steps_abs"]
    if expected["crashed"] and got["crashed"]:
        assert got["crash_time"] == pytest.approx(expected["crash_time"], abs=tol["crash_time_abs"])
    assert got["return"] == pytest.approx(expected["return"], rel=tol["return_rel"])
    assert got["rmse"] == pytest.approx(expected["rmse"], rel=tol["rmse_rel"])
