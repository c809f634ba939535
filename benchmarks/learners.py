"""Learners next to the model-based laws: canonical RMSE and crash rates along the model-error axes.

    python benchmarks/learners.py --scenario paper
    python benchmarks/learners.py --scenario frigate-turns --agents ppo-residual ppo pid zd
    python benchmarks/learners.py --agents base:gamma=200,error_limit=0.005 zd:gamma=50

For every agent spec: the canonical episode (RMSE, crash), then each axis of the robustness map
alone, the drift error (phi1 and phi2 off by the same relative amount) and the phi0 error, at
every level, on the canonical scenario (deterministic: one episode a level) and on ``--seeds``
held-out seeds of ``NAME-random`` (crash rate per level). The margin of an axis is the largest
level whose episodes all survive, on both signs. ``base:KEY=VALUE,...`` runs the residual
learners' base law alone (``agents.residual.ResidualLaw`` fields, the action held at 0).
Episodes run as one batch per agent through the batched rollout (the benchmark's path). Prints
a markdown table, writes JSON to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import ship_course_env  # noqa: F401  (registers ShipCourse-v0)
from agents import make_agent, parse_agent_spec
from agents.base import Agent
from agents.residual import ResidualBaseAgent, ResidualLaw
from ship_course_env.rollout import rollout_batch

LEVELS = (0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.5)
AXES = {"drift": lambda e: (0.0, e, e), "phi0": lambda e: (e, 0.0, 0.0)}
PAPER_AGENTS = (
    "ppo-residual",
    "sac-residual",
    "ppo-gain",
    "ppo",
    "sac",
    "zd",
    "zd:gamma=20",
    "zd:gamma=50",
    "azg",
)
SEED0 = 10_000  # the benchmark's held-out seeds


def cases() -> list[tuple[str, float, tuple[float, float, float]]]:
    out = [("nominal", 0.0, (0.0, 0.0, 0.0))]
    for axis, error in AXES.items():
        for level in LEVELS:
            for sign in (1.0, -1.0):
                out.append((axis, sign * level, error(sign * level)))
    return out


def build_agent(spec: str, env: gym.Env) -> Agent:
    """``make_agent(spec, env)``, or for ``base:KEY=VALUE,...`` the residual learners' base law
    alone (:class:`agents.residual.ResidualBaseAgent` of ``ResidualLaw(KEY=VALUE, ...)``)."""
    name, params = parse_agent_spec(spec)
    if name != "base":
        return make_agent(spec, env)
    agent = ResidualBaseAgent(env, ResidualLaw.from_dict(params))
    agent.spec = spec
    return agent


def run_agent(spec: str, scenario: str, seeds: list[int]) -> list[dict]:
    """Every (case, seed) episode of one agent, as one batch."""
    table = [(c, s) for c in cases() for s in seeds]
    env = gym.make_vec("ShipCourse-v0", num_envs=len(table), scenario=scenario)
    agent = build_agent(spec, env)
    per_env = [{"model_error": c[2]} for c, _ in table]
    start = time.perf_counter()
    trajectories = rollout_batch(env, agent, [s for _, s in table], per_env=per_env)
    wall = time.perf_counter() - start
    out = []
    for (case, seed), traj in zip(table, trajectories):
        m = traj.metrics()
        out.append({"axis": case[0], "level": case[1], "seed": seed, "rmse": m["rmse"],
                    "crashed": bool(m["crashed"]), "return": m["return"]})  # fmt: skip
    env.close()
    print(f"  {spec} on {scenario}: {len(table)} episodes in {wall:.0f} s", flush=True)
    return out


def margin(rows: list[dict], axis: str) -> float:
    """Largest level with no crash on either sign (and none below it)."""
    best = 0.0
    for level in LEVELS:
        cell = [r for r in rows if r["axis"] == axis and abs(abs(r["level"]) - level) < 1e-12]
        if any(r["crashed"] for r in cell):
            break
        best = level
    return best


def crash_rate(rows: list[dict], axis: str, bound: float) -> float:
    cell = [r for r in rows if r["axis"] == axis and 0.0 < abs(r["level"]) <= bound + 1e-12]
    return float(np.mean([r["crashed"] for r in cell])) if cell else math.nan


def summarize(spec: str, canonical: list[dict], randomized: list[dict], uses_model: bool) -> dict:
    nominal = next(r for r in canonical if r["axis"] == "nominal")
    rnd_nominal = [r for r in randomized if r["axis"] == "nominal"]
    return {
        "agent": spec,
        "uses_model": uses_model,
        "canonical_rmse": nominal["rmse"],
        "canonical_crashed": nominal["crashed"],
        "canonical_return": nominal["return"],
        "margin_drift": margin(canonical, "drift"),
        "margin_phi0": margin(canonical, "phi0"),
        "random_nominal_crash_rate": float(np.mean([r["crashed"] for r in rnd_nominal])),
        "random_nominal_rmse_median": float(np.median([r["rmse"] for r in rnd_nominal])),
        "random_nominal_rmse_mean": float(np.mean([r["rmse"] for r in rnd_nominal])),
        "random_margin_drift": margin(randomized, "drift"),
        "random_margin_phi0": margin(randomized, "phi0"),
        "random_crash_drift_10": crash_rate(randomized, "drift", 0.1),
        "random_crash_phi0_20": crash_rate(randomized, "phi0", 0.2),
    }


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--scenario", default="paper")
    p.add_argument("--agents", nargs="+", default=None)
    p.add_argument("--seeds", type=int, default=10, help="held-out seeds of NAME-random")
    p.add_argument("--out", default=None, help="JSON file (default: results/learners-NAME.json)")
    args = p.parse_args(argv)
    specs = args.agents or list(PAPER_AGENTS)
    seeds = [SEED0 + k for k in range(args.seeds)]
    rows, raw = [], {}
    for spec in specs:
        try:
            probe = build_agent(spec, gym.make("ShipCourse-v0", scenario=args.scenario))
        except FileNotFoundError as exc:
            print(f"  {spec}: skipped ({exc})")
            continue
        canonical = run_agent(spec, args.scenario, [SEED0])
        randomized = run_agent(spec, args.scenario + "-random", seeds)
        raw[spec] = {"canonical": canonical, "random": randomized}
        rows.append(summarize(spec, canonical, randomized, bool(probe.uses_model)))
    print("\n| agent | model | canonical RMSE | crash | margin drift / phi0 | random: crash "
          "nominal, drift <=10 %, phi0 <=20 % | random margin drift / phi0 |")  # fmt: skip
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(
            f"| {r['agent']} | {'yes' if r['uses_model'] else 'no'} | {r['canonical_rmse']:.3g} "
            f"| {'yes' if r['canonical_crashed'] else 'no'} | {r['margin_drift']:.0%} / "
            f"{r['margin_phi0']:.0%} | {r['random_nominal_crash_rate']:.0%}, "
            f"{r['random_crash_drift_10']:.0%}, {r['random_crash_phi0_20']:.0%} | "
            f"{r['random_margin_drift']:.0%} / {r['random_margin_phi0']:.0%} |"
        )
    out = Path(args.out or f"results/learners-{args.scenario}.json")
    out.parent.mkdir(parents=True, exist_ok=True)
    meta = {"scenario": args.scenario, "levels": LEVELS, "seeds": seeds, "canonical_seed": SEED0}
    out.write_text(json.dumps({**meta, "summary": rows, "episodes": raw}, indent=1) + "\n")
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
