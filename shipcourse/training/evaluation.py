"""Held-out evaluation of a policy during training, on the standard env and reward."""

from __future__ import annotations

import math
from typing import Any

import gymnasium as gym
import numpy as np

import ship_course_env
from agents.action_map import ActionMap
from agents.learned import LearnedAgent
from ship_course_env.rollout import rollout
from ship_course_env.scenarios import randomized_variant, singular_corner

from .config import base_scenario

# Held-out evaluation seeds: training envs are seeded from the run seed (small integers), so
# these never coincide with a training episode's seed.
HELD_OUT_SEED = 1_000_003


#: Model errors (phi0, phi1, phi2) of the perturbed held-out episodes, taken in turn: drift and
#: phi0 errors of both signs, at levels that ZD at a tuned gain survives.
PERTURBATIONS = ((0.0, 0.1, 0.1), (0.0, -0.1, -0.1), (0.2, 0.0, 0.0), (-0.2, 0.0, 0.0))


def run_episode(
    model: Any,
    obs_rms: Any,
    action_map: ActionMap,
    env: gym.Env,
    seed: int,
    options: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Return, length, crash flag and RMS heading error of one episode on the standard env."""
    agent = LearnedAgent.from_model(env, model, obs_rms, action_map)
    m = rollout(env, agent, seed, options).metrics()
    return {
        "return": m["return"],
        "length": m["steps"],
        "crashed": float(m["crashed"]),
        "rms_error": m["rmse"],
        "t_end": m["t_end"],
    }


def evaluate(
    model: Any,
    obs_rms: Any,
    action_map: ActionMap,
    scenario: str,
    n_random: int,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Metrics on the canonical scenario (one episode: it is deterministic), on ``n_random``
    held-out seeds of its randomized variant, on ``n_random`` more with a model error
    (``PERTURBATIONS``, in turn) and, where phi0's offset is randomized, on ``n_random`` more at
    its near-singular corner (:func:`singular_corner`), with the standard action space and reward.

    ``env_kwargs`` change the task for every agent alike (``train.py --env``); a config's
    training-only curriculum overrides never reach the evaluation.
    """
    env_kwargs = dict(env_kwargs or {})
    base = base_scenario(scenario)
    out: dict[str, float] = {}
    perturbed = [HELD_OUT_SEED + 1 + n_random + i for i in range(n_random)]
    corner = singular_corner(randomized_variant(base))
    singular = [HELD_OUT_SEED + 1 + 2 * n_random + i for i in range(n_random if corner else 0)]
    for label, name, seeds, overrides in (
        ("canonical", base, [HELD_OUT_SEED], {}),
        ("random", randomized_variant(base), [HELD_OUT_SEED + 1 + i for i in range(n_random)], {}),
        ("perturbed", randomized_variant(base), perturbed, {}),
        ("singular", randomized_variant(base), singular, corner),
    ):
        if not seeds:
            continue
        env = gym.make(ship_course_env.ENV_ID, scenario=name, **{**env_kwargs, **overrides})
        runs = [
            run_episode(model, obs_rms, action_map, env, s, _perturbation(label, k))
            for k, s in enumerate(seeds)
        ]
        env.close()
        for key in ("return", "length", "crashed", "rms_error"):
            out[f"{label}/{key}"] = float(np.mean([r[key] for r in runs]))
        out[f"{label}/min_return"] = float(np.min([r["return"] for r in runs]))
    return out


def _perturbation(label: str, k: int) -> dict[str, Any] | None:
    if label != "perturbed":
        return None
    return {"model_error": PERTURBATIONS[k % len(PERTURBATIONS)]}


#: What a crash in the selection episodes costs the score: more than any return (per-step rewards
#: lie in [0, 1] and no preset's episode has 1e6 steps), so a checkpoint that crashes any of
#: them ranks below every crash-free one, and fewer crashes rank above more.
CRASH_RANK = 1e9


def eval_score(metrics: dict[str, float]) -> float:
    """One number to pick the best model: the mean return of the held-out randomized episodes,
    plain, perturbed and at phi0's near-singular corner (not the canonical episode, which is the
    benchmark's test, unless no held-out episode was run), minus ``CRASH_RANK`` times their
    crash rate: the return ranks crash-free checkpoints, and a crash anywhere outranks any
    return difference."""
    labels = ("random", "perturbed", "singular")
    if not any(f"{label}/return" in metrics for label in labels):
        labels = ("canonical",)  # --eval-episodes 0: only the canonical episode was run
    values = [metrics[f"{label}/return"] for label in labels if f"{label}/return" in metrics]
    if not values:
        return -math.inf
    crashes = [
        metrics.get(f"{label}/crashed", 0.0) for label in labels if f"{label}/return" in metrics
    ]
    return float(np.mean(values) - CRASH_RANK * np.mean(crashes))
