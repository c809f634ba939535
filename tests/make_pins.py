"""Regenerate the behaviour pins: ``python tests/make_pins.py`` (from any directory).

Runs every registered agent (scripted controllers and every shipped policy) on the canonical
episodes (each preset scenario with the first benchmark seed, 10000) through the one episode
loop, and writes ``tests/data/pins.json``: per agent and scenario, crashed or not, the crash
time, the return, the RMSE and the step count, or the reason the agent cannot be built there
(no shipped policy for that scenario). ``tests/test_pins.py`` replays them.

These are regression pins: they say what the code did when they were written, not what is
right. Regenerate them (and read the diff) whenever a change is meant to move a number: the
reward, a controller, a shipped policy. ``--only AGENT...`` and ``--scenarios NAME...`` rewrite
just those entries.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parent.parent
if str(ROOT) not in sys.path:  # run as a script from anywhere: import this checkout
    sys.path.insert(0, str(ROOT))

# The checkout's shipped policies (an editable install elsewhere would serve its own models/).
os.environ.setdefault("SHIPCOURSE_MODELS_DIR", str(ROOT / "models"))

import gymnasium as gym  # noqa: E402

import agents  # noqa: E402
import ship_course_env  # noqa: E402
from agents.base import ScenarioNotSupported  # noqa: E402
from ship_course_env.rollout import rollout  # noqa: E402

PINS = Path(__file__).resolve().parent / "data" / "pins.json"
SCENARIOS = ("paper", "frigate-turns", "frigate-waves", "mariner-slowdown")
SEED = 10_000  # the benchmark's first held-out seed
#: Floors of the replay's tolerances: relative on return and RMSE, absolute on the crash time.
#: Each pin widens them to 10x what a 1e-12 rad change of the initial heading moves it (the
#: crashing paper episodes are that sensitive: without fused multiply-adds, azg-literal's
#: return moves by 1.6e-3), so a rounding-level difference never fails a pin.
FLOOR = {"return_rel": 1e-6, "rmse_rel": 1e-6, "crash_time_abs": 1e-9, "steps_abs": 0}
PERTURBATION = 1e-12  # rad on the initial heading


def episode(env: gym.Env, agent: Any, options: dict[str, Any] | None = None) -> dict[str, Any]:
    m = rollout(env, agent, SEED, options).metrics()
    return {k: m[k] for k in ("crashed", "crash_time", "return", "rmse", "steps")}


def pin(agent_name: str, scenario: str, tolerance: bool = True) -> dict[str, Any]:
    """One canonical episode of ``agent_name`` on ``scenario``: the pinned numbers (and, with
    ``tolerance``, the pin's tolerances from a perturbed rerun)."""
    env = gym.make(ship_course_env.ENV_ID, scenario=scenario)
    try:
        agent = agents.make_agent(agent_name, env.unwrapped)
    except (FileNotFoundError, ScenarioNotSupported) as exc:  # no shipped policy, or plant
        return {"skipped": str(exc).split(":")[0]}  # "no shipped ppo policy for scenario ..."
    out = episode(env, agent)
    if not tolerance:
        return out
    _, info = env.reset(seed=SEED)
    moved = episode(env, agent, {"initial_yaw": info["yaw_true"] + PERTURBATION})
    tol = dict(FLOOR)
    tol["return_rel"] = max(tol["return_rel"], 10 * _relative(moved["return"], out["return"]))
    tol["rmse_rel"] = max(tol["rmse_rel"], 10 * _relative(moved["rmse"], out["rmse"]))
    tol["steps_abs"] = 10 * abs(moved["steps"] - out["steps"])
    if out["crashed"] and moved["crashed"]:
        shift = abs(moved["crash_time"] - out["crash_time"])
        tol["crash_time_abs"] = max(tol["crash_time_abs"], 10 * shift)
    elif out["crashed"] != moved["crashed"]:
        tol["crash_time_abs"] = math.inf  # on the edge of crashing: only the numbers are pinned
    return {**out, "tolerance": tol}


def _relative(a: float, b: float) -> float:
    return abs(a - b) / max(abs(b), 1e-300)


def generate(only: list[str] | None = None, scenarios: list[str] | None = None) -> dict:
    old = json.loads(PINS.read_text()) if PINS.exists() else {"pins": {}}
    names = only or agents.list_agents()
    chosen = scenarios or list(SCENARIOS)
    pins: dict[str, dict[str, Any]] = {} if not (only or scenarios) else old["pins"]
    for name in names:
        for scenario in chosen:
            t0 = time.perf_counter()
            pins.setdefault(name, {})[scenario] = result = pin(name, scenario)
            took = time.perf_counter() - t0
            print(f"{name:12s} {scenario:18s} {took:6.1f} s  {result}", flush=True)
    return {
        "command": "python tests/make_pins.py",
        "seed": SEED,
        "tolerance_floor": FLOOR,
        "pins": {a: dict(sorted(p.items())) for a, p in sorted(pins.items())},
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", metavar="AGENT", help="regenerate these agents")
    parser.add_argument("--scenarios", nargs="+", choices=SCENARIOS, help="only these")
    args = parser.parse_args(argv)
    doc = generate(args.only, args.scenarios)
    PINS.parent.mkdir(exist_ok=True)
    PINS.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {PINS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
