"""Training the residual learners (``ppo-residual``, ``sac-residual``, ``ppo-gain``).

    python -m shipcourse.training.residual --learner ppo-residual --scenario paper --seed 0
    python -m shipcourse.training.residual --learner sac-residual --scenario paper --ship

* :class:`ResidualVecEnv`: an SB3 ``VecEnv`` over the native vector env in which one step is one
  decision: the policy's action is held for ``hold`` control intervals while
  :class:`agents.residual.ResidualLaw` recomputes the command every interval (the same code the
  agent runs); the reward is the env's, summed over the held intervals.
* :class:`Randomization`: robust training. Each episode draws a model error for one parameter
  group (``phi0`` alone, ``drift`` = phi1 and phi2 independently, ``drift_corr`` = both by the
  same factor, ``both`` = all three independently, ``both_corr``, ``none``), on top of the
  ``NAME-random`` draws of the phi0 schedule, the reference and the initial state; optionally
  wider initial states, an ``action_delay`` and sensor noise.
* A law with ``predict_steps`` (``ppo-delay``) reads the info rows its
  :class:`agents.predictor.DelayPredictor` predicts across the identified command delay.
* Selection: every ``eval_every`` decisions (a whole number of PPO rollouts) the deterministic
  policy runs on held-out seeds of ``NAME-random`` with held-out perturbations drawn from the
  same distribution, through the benchmark's batched rollout on the standard env; the best mean
  return is kept. The canonical episode is evaluated and recorded, never used for selection.
* Configs: blocks ``residual-SCENARIO`` / ``gain-SCENARIO`` of ``configs/ppo.yml`` and
  ``configs/sac.yml`` (the SB3 keys plus ``residual_law`` and ``randomization``; optionally
  ``action_cost``, a training-only reward cost ``action_cost * a^2`` per control interval, and
  ``zero_action_init``, the action layer zeroed so that training starts from the base law).
"""

from __future__ import annotations

import argparse
import json
import math
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3.common.vec_env import VecEnv

from agents.action_map import ActionMap
from agents.residual import (
    BLOCK_PREFIX,
    LEARNERS,
    POLICY_OBS_SIZE,
    RESIDUAL_AGENTS,
    FrameStack,
    ResidualLaw,
)
from ship_course_env.batch import M_REWARD
from ship_course_env.rollout import rollout_batch
from ship_course_env.scenarios import randomized_variant, scenario_family
from ship_course_env.vector_env import ShipCourseVectorEnv
from shipcourse.util.atomic import atomic_write_text
from shipcourse.util.provenance import git_commit, package_versions

from .checkpoints import save_policy
from .config import CONFIG_DIR, model_kwargs
from .evaluation import HELD_OUT_SEED
from .plan import evaluation_period

GROUPS = ("none", "phi0", "drift", "drift_corr", "both", "both_corr")
#: Held-out selection seeds (training envs are seeded from the run seed, small integers).
SELECTION_SEED = 3_000_017


# ---- robust randomization ------------------------------------------------------------------------
@dataclass(frozen=True)
class Randomization:
    """Per-episode perturbations of training (reset options of the env)."""

    groups: tuple[tuple[str, float], ...] = (("none", 0.0),)
    initial_yaw: float = 0.0  # > 0: draw the initial heading in +-this (rad), wider than -random
    initial_yaw_rate: float = 0.0
    action_delay: float = 0.0  # largest delay (s); drawn in whole control intervals
    yaw_noise_std: float = 0.0  # largest sensor noise std (rad, rad/s), drawn uniformly
    yaw_rate_noise_std: float = 0.0

    def __post_init__(self) -> None:
        for item in self.groups:
            if not (isinstance(item, (tuple, list)) and len(item) == 2 and item[0] in GROUPS):
                raise ValueError(
                    f"randomization group {item!r}: must be [name, bound], name in {GROUPS}"
                )
            if not 0.0 <= float(item[1]) <= 0.9:
                raise ValueError(f"randomization group {item!r}: bound must lie in [0, 0.9]")
        for name in (
            "initial_yaw",
            "initial_yaw_rate",
            "action_delay",
            "yaw_noise_std",
            "yaw_rate_noise_std",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"randomization {name}={v!r}: must be a number >= 0")

    @classmethod
    def from_config(cls, data: dict[str, Any] | None) -> Randomization:
        data = dict(data or {})
        if "groups" in data:
            data["groups"] = tuple(tuple(g) for g in data["groups"])
        return cls(**data)

    def draw(self, rng: np.random.Generator, dt: float) -> dict[str, Any]:
        """Reset options of one episode."""
        name, bound = self.groups[int(rng.integers(len(self.groups)))]
        e = np.zeros(3)
        if name == "phi0":
            e[0] = rng.uniform(-bound, bound)
        elif name == "drift":
            e[1:] = rng.uniform(-bound, bound, 2)
        elif name == "drift_corr":
            e[1:] = rng.uniform(-bound, bound)
        elif name == "both":
            e[:] = rng.uniform(-bound, bound, 3)
        elif name == "both_corr":
            e[:] = rng.uniform(-bound, bound)
        options: dict[str, Any] = {"model_error": tuple(float(x) for x in e)}
        if self.initial_yaw > 0.0:
            options["initial_yaw"] = float(rng.uniform(-self.initial_yaw, self.initial_yaw))
        if self.initial_yaw_rate > 0.0:
            r = self.initial_yaw_rate
            options["initial_yaw_rate"] = float(rng.uniform(-r, r))
        if self.action_delay > 0.0:
            options["action_delay"] = int(rng.integers(round(self.action_delay / dt) + 1)) * dt
        if self.yaw_noise_std > 0.0:
            options["yaw_noise_std"] = float(rng.uniform(0.0, self.yaw_noise_std))
        if self.yaw_rate_noise_std > 0.0:
            options["yaw_rate_noise_std"] = float(rng.uniform(0.0, self.yaw_rate_noise_std))
        return options


# ---- the training env ----------------------------------------------------------------------------
class ResidualVecEnv(VecEnv):
    """One decision per step over ``hold`` control intervals of the native vector env."""

    def __init__(
        self,
        law: ResidualLaw,
        scenario: str = "paper-random",
        n_envs: int = 4,
        randomization: Randomization | None = None,
        seed: int = 0,
        action_cost: float = 0.0,
        **overrides: Any,
    ) -> None:
        if not (math.isfinite(action_cost) and action_cost >= 0.0):
            raise ValueError(f"action_cost={action_cost!r}: must be a number >= 0")
        self.action_cost = float(action_cost)
        self.venv = ShipCourseVectorEnv(num_envs=n_envs, scenario=scenario, **overrides)
        if self.venv.scenario.action_mode != "angle":
            raise ValueError("the residual law commands rudder angles: action_mode must be 'angle'")
        self.law = law
        self.randomization = randomization or Randomization()
        obs_space = spaces.Box(-10.0, 10.0, (law.obs_size,), np.float32)
        self.render_mode = None  # SB3 reads it in __init__ (nothing renders here)
        super().__init__(n_envs, obs_space, spaces.Box(-1.0, 1.0, (1,), np.float32))
        self._seed = int(seed)
        self._draws = np.random.default_rng([self._seed, 7])  # perturbations, apart from the env
        self.dt = float(self.venv.dt)
        n = n_envs
        self._integral, self._last = np.zeros(n), np.zeros(n)
        self._ep_return, self._ep_length = np.zeros(n), np.zeros(n, dtype=np.int64)
        self._feat = np.zeros((n, POLICY_OBS_SIZE), dtype=np.float32)
        self._stack = FrameStack(n, law.stack)
        # The predictor base (law.predict_steps > 0): the law reads the rows predicted across the
        # identified delay, as the agent does.
        self._predictor = law.make_predictor(n, self.dt)
        self._cmd = np.zeros(n)
        self._actions = np.zeros(n)

    def _start(self, i: int, seed: int | None) -> None:
        self.venv._reset_env(i, seed, self.randomization.draw(self._draws, self.dt))
        self._integral[i] = self._last[i] = self._ep_return[i] = 0.0
        self._ep_length[i] = 0
        self._stack.restart(i)
        if self._predictor is not None:
            self._predictor.restart(i)

    def _rows(self) -> np.ndarray:
        # The info rows the law reads: measured, or predicted across the delay.
        info = self.venv.batch.info
        return info if self._predictor is None else self._predictor.predict(info)

    def _observe(self, rows: np.ndarray | None = None) -> np.ndarray:
        """The policy's observation; a new frame for ``rows`` (default: every env)."""
        batch = self.venv.batch
        self.law.features(batch.obs, self._rows(), self._integral, self._last, self._feat)
        return self._stack.push(self._feat, rows)

    def reset(self) -> np.ndarray:
        for i in range(self.num_envs):
            self._start(i, self._seed + i)
        self.venv._started = True
        return self._observe()

    def seed(self, seed: int | None = None) -> list[int | None]:
        self._seed = int(seed or 0)
        return [self._seed + i for i in range(self.num_envs)]

    def step_async(self, actions: np.ndarray) -> None:
        a = np.asarray(actions, dtype=np.float64).reshape(self.num_envs)
        self._actions = np.clip(np.nan_to_num(a), -1.0, 1.0)

    def step_wait(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[dict[str, Any]]]:
        venv, batch, law = self.venv, self.venv.batch, self.law
        n = self.num_envs
        done = np.zeros(n, dtype=np.bool_)
        reward = np.zeros(n)
        rngs = venv._rngs
        # Training-only cost of the correction, per control interval: the policy pays for any
        # action that does not buy accuracy, so its nominal correction stays near 0 (the base).
        cost = self.action_cost * self._actions**2
        for _ in range(law.hold):
            law.commands(self._actions, self._rows(), self._cmd)
            if self._predictor is not None:
                self._predictor.record(self._cmd)
            batch.step(self._cmd, rngs, ~done)
            r = batch.measured[:, M_REWARD] - cost
            reward += np.where(done, 0.0, r)
            law.integrate(self._integral, batch.info, self.dt)
            done |= batch.crashed | (batch.steps >= batch.n_steps)
            if done.all():
                break
        self._last[:] = self._actions
        self._ep_return += reward
        self._ep_length += 1
        obs = self._observe()
        infos: list[dict[str, Any]] = [{} for _ in range(n)]
        if done.any():
            for i in np.flatnonzero(done):
                crashed = bool(batch.crashed[i])
                infos[i] = {
                    "terminal_observation": obs[i].copy(),
                    "TimeLimit.truncated": not crashed,
                    "episode": {
                        "r": float(self._ep_return[i]),
                        "l": int(self._ep_length[i]),
                        "t": 0.0,
                    },
                    "crashed": crashed,
                }
                self._start(int(i), None)
            obs = self._observe(np.flatnonzero(done))
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def get_attr(self, attr_name: str, indices: Any = None) -> list[Any]:
        return [getattr(self, attr_name) for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: Any = None) -> None:
        setattr(self, attr_name, value)

    def env_method(self, method_name: str, *args: Any, indices: Any = None, **kw: Any) -> list:
        return [None for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type, indices: Any = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]


# ---- evaluation through the benchmark's batched rollout -------------------------------------------
def evaluate_law(
    model: Any,
    law: ResidualLaw,
    learner: str,
    scenario: str,
    cases: list[dict[str, Any]],
    seeds: list[int],
    **overrides: Any,
) -> list[dict[str, Any]]:
    """One episode per (case, seed) on the standard env: the agent's own ``act`` path."""
    per_env = [dict(case) for case in cases for _ in seeds]
    all_seeds = [s for _ in cases for s in seeds]
    env = gym.make_vec("ShipCourse-v0", num_envs=len(per_env), scenario=scenario, **overrides)
    agent = RESIDUAL_AGENTS[learner].from_model(env, model, law)
    out = []
    for case, traj in zip(per_env, rollout_batch(env, agent, all_seeds, per_env=per_env)):
        m = traj.metrics()
        out.append(
            {
                "case": case,
                "return": m["return"],
                "rmse": m["rmse"],
                "crashed": bool(m["crashed"]),
                "t_end": m["t_end"],
            }
        )
    env.close()
    return out


def selection_cases(randomization: Randomization, dt: float, n: int) -> list[dict[str, Any]]:
    """``n`` held-out perturbations drawn from the training distribution (fixed seed)."""
    rng = np.random.default_rng(SELECTION_SEED)
    return [randomization.draw(rng, dt) for _ in range(n)]


def summarize(results: list[dict[str, Any]]) -> dict[str, float]:
    return {
        "return": float(np.mean([r["return"] for r in results])),
        "crash_rate": float(np.mean([r["crashed"] for r in results])),
        "rmse_median": float(np.median([r["rmse"] for r in results])),
    }


# ---- configs and training ------------------------------------------------------------------------
def block_name(learner: str, scenario: str) -> str:
    prefix = BLOCK_PREFIX.get(learner, LEARNERS[learner][1])
    return f"{prefix}-{scenario_family(scenario)}"


def load_block(learner: str, scenario: str, path: str | Path | None = None) -> dict[str, Any]:
    """The config block ``residual-SCENARIO`` / ``gain-SCENARIO`` of ``configs/ALGO.yml``."""
    import yaml

    algo = LEARNERS[learner][0]
    path = Path(path) if path is not None else CONFIG_DIR / f"{algo}.yml"
    blocks = yaml.safe_load(path.read_text())
    name = block_name(learner, scenario)
    if not isinstance(blocks, dict) or not isinstance(blocks.get(name), dict):
        have = [k for k in (blocks or {}) if k.startswith(("residual-", "gain-"))]
        raise ValueError(f"config {path} has no block {name!r} (has: {', '.join(have)})")
    return json.loads(json.dumps(blocks[name]))


def make_model(learner: str, env: VecEnv, config: dict[str, Any], seed: int) -> Any:
    from stable_baselines3 import PPO, SAC

    algo = LEARNERS[learner][0]
    skip = {
        "residual_law",
        "randomization",
        "eval_every",
        "n_selection",
        "eval_kwargs",
        "action_cost",
        "zero_action_init",
    }
    kwargs = model_kwargs({k: v for k, v in config.items() if k not in skip})
    cls = {"ppo": PPO, "sac": SAC}[algo]
    model = cls(
        config.get("policy", "MlpPolicy"), env, seed=seed, device="cpu", verbose=0, **kwargs
    )
    if config.get("zero_action_init", False):
        zero_action_layer(model)
    return model


def zero_action_layer(model: Any) -> None:
    """Zero the layer that outputs the action's mean (PPO ``action_net``, SAC ``actor.mu``), so
    the untrained deterministic policy is exactly the base law (a = 0). SAC's default init
    leaves a state-dependent offset of a few tenths that short training does not remove."""
    import torch

    layer = model.actor.mu if hasattr(model, "actor") else model.policy.action_net
    with torch.no_grad():
        layer.weight.zero_()
        layer.bias.zero_()


def eval_interval(learner: str, config: dict[str, Any], requested: int | None) -> int:
    """Decisions between held-out evaluations: a whole number of PPO rollouts
    (:func:`~shipcourse.training.plan.evaluation_period`)."""
    rollout = 0
    if LEARNERS[learner][0] == "ppo":
        rollout = int(config["n_steps"]) * int(config.get("n_envs", 1))
    return evaluation_period(requested, int(config.get("eval_every", 50_000)), rollout)


@dataclass
class Setup:
    """What one residual run trains on and is selected on (from its config block)."""

    config: dict[str, Any]
    law: ResidualLaw
    randomization: Randomization
    env: ResidualVecEnv
    family: str
    cases: list[dict[str, Any]]
    eval_kwargs: dict[str, Any]
    meta: dict[str, Any]


def setup(learner: str, scenario: str, seed: int, config_path: str | Path | None) -> Setup:
    """The config block, the law, the training env, the held-out selection cases and the policy
    files' metadata of a run."""
    config = load_block(learner, scenario, config_path)
    law = ResidualLaw.from_dict(config.get("residual_law", {}))
    randomization = Randomization.from_config(config.get("randomization"))
    env_kwargs = dict(config.get("env_kwargs", {}))
    family = scenario_family(scenario)
    train_scenario = env_kwargs.pop("scenario", randomized_variant(family))
    action_cost = float(config.get("action_cost", 0.0))
    env = ResidualVecEnv(
        law, train_scenario, int(config.get("n_envs", 4)), randomization, seed,
        action_cost=action_cost, **env_kwargs,
    )  # fmt: skip
    cases = selection_cases(randomization, env.dt, int(config.get("n_selection", 8)))
    meta = {
        "algo": LEARNERS[learner][0],
        "learner": learner,
        "scenario": family,
        "train_scenario": train_scenario,
        "residual_law": law.to_dict(),
        "randomization": asdict(randomization),
        "action_cost": action_cost,
        "action_map": asdict(ActionMap()),
        "uses_model": True,
        "config": config,
        "seed": seed,
        "versions": package_versions(),
        "git_commit": git_commit(),
    }
    eval_kwargs = dict(config.get("eval_kwargs", {}))  # e.g. a short horizon in tests
    return Setup(config, law, randomization, env, family, cases, eval_kwargs, meta)


def selection_metrics(learner: str, s: Setup) -> Any:
    """The held-out evaluation of a residual run (``HeldOutEval``'s ``evaluate_fn``): the
    selection episodes (``selection/*``: mean return, crash rate, median RMSE) and the canonical
    episode (``canonical/*``: recorded, never selecting)."""

    def evaluate_fn(model: Any) -> dict[str, float]:
        held = evaluate_law(
            model, s.law, learner, randomized_variant(s.family), s.cases, [SELECTION_SEED],
            **s.eval_kwargs,
        )  # fmt: skip
        canon = evaluate_law(
            model, s.law, learner, s.family, [{}], [HELD_OUT_SEED], **s.eval_kwargs
        )
        metrics = {f"selection/{k}": v for k, v in summarize(held).items()}
        metrics.update({"canonical/rmse": canon[0]["rmse"]})
        metrics["canonical/crashed"] = float(canon[0]["crashed"])
        return metrics

    return evaluate_fn


def build_or_restore(
    learner: str, s: Setup, seed: int, out: Path, total: int, resume: bool
) -> tuple[Any, dict[str, Any]]:
    """A fresh model, or the last checkpoint of the run in ``out`` (``resume``), and its state
    (the same checkpoint files as ``train.py``'s: :class:`~.callbacks.ResumableCheckpoint`)."""
    ckpt = out / "checkpoints"
    if not resume:
        state = {"algo": learner, "scenario": s.family, "seed": seed, "total_timesteps": total}
        return make_model(learner, s.env, s.config, seed), state
    from stable_baselines3 import PPO, SAC

    from . import run_state
    from .checkpoints import check_checkpoint_files, read_checkpoint_state

    state = read_checkpoint_state(ckpt / "state.json")
    check_checkpoint_files(ckpt, normalized=False)
    if (state["algo"], state["scenario"]) != (learner, s.family):
        raise ValueError(f"--resume: {out} holds a {state['algo']} run on {state['scenario']}")
    if total < state["num_timesteps"]:
        raise ValueError(f"--timesteps={total}: the run already has {state['num_timesteps']}")
    state["total_timesteps"] = total
    cls = {"ppo": PPO, "sac": SAC}[LEARNERS[learner][0]]
    # Checkpoints are the run's own files (trusted, docs/security.md): SB3's loader unpickles.
    model = cls.load(str(ckpt / "last_model.zip"), env=s.env, device="cpu")
    if (ckpt / "last_replay_buffer.pkl").exists() and hasattr(model, "load_replay_buffer"):
        model.load_replay_buffer(str(ckpt / "last_replay_buffer.pkl"))
    continued = run_state.resume(model, ckpt / run_state.FILE, None)
    print(f"resuming at decision {model.num_timesteps} of {total}: {continued}", flush=True)
    return model, state


def rollout_steps(learner: str, s: Setup) -> int:
    """Decisions per PPO rollout; 1 for SAC: both evaluate between rollouts, after the update
    that ends one (as this trainer always has), so an evaluation sees the trained model."""
    if LEARNERS[learner][0] != "ppo":
        return 1
    return int(s.config.get("n_steps", 2048)) * s.env.num_envs


def train(
    learner: str,
    scenario: str,
    seed: int,
    out: Path,
    timesteps: int | None = None,
    eval_every: int | None = None,
    config_path: str | Path | None = None,
    progress: bool = True,
    resume: bool = False,
) -> dict[str, Any]:
    """Train one seed with ``train.py``'s callbacks (held-out selection keeping ``best.*``,
    resumable checkpoints); writes ``out/best.*``, ``out/final.*``, ``out/checkpoints/`` and
    ``out/metadata.json``. ``resume`` continues the run in ``out`` to ``timesteps``."""
    import torch

    from .callbacks import HeldOutEval, ResumableCheckpoint

    torch.set_num_threads(1)
    s = setup(learner, scenario, seed, config_path)
    total = int(timesteps or s.config.get("n_timesteps", 200_000))
    every = min(eval_interval(learner, s.config, eval_every), total)
    out.mkdir(parents=True, exist_ok=True)
    model, state = build_or_restore(learner, s, seed, out, total, resume)
    started, prior_wall = time.time(), float(state.get("wall_time", 0.0))
    checkpoint = ResumableCheckpoint(out / "checkpoints", max(every, 1), state, started, prior_wall)
    best = state.get("best_score")
    evaluator = HeldOutEval(
        out, every, s.family, 0, ActionMap(), s.meta,
        best_score=best if best is not None else -math.inf,
        history=state.get("eval_history", []),
        wall_clock=lambda: prior_wall + time.time() - started,
        rollout=rollout_steps(learner, s),
        last_step=state.get("last_eval_step"),
        evaluate_fn=selection_metrics(learner, s),
        score_fn=lambda metrics: metrics["selection/return"],
        selected="best mean return on held-out randomized perturbed episodes",
    )  # fmt: skip
    checkpoint.evaluator = evaluator
    remaining = total - int(model.num_timesteps)
    if remaining > 0:
        model.learn(
            remaining, callback=[checkpoint, evaluator], reset_num_timesteps=not resume,
            progress_bar=progress,
        )  # fmt: skip
    checkpoint.save()
    if evaluator._last < model.num_timesteps or not evaluator.history:
        evaluator.run()  # the evaluation at the budget
    wall = round(prior_wall + time.time() - started, 1)
    done = int(model.num_timesteps)
    save_policy(model, None, out / "final", dict(s.meta, steps=done, wall_time_s=wall))
    run = dict(s.meta, steps=done, wall_time_s=wall, eval_history=evaluator.history)
    atomic_write_text(out / "metadata.json", json.dumps(run, indent=2, default=str) + "\n")
    return run


def ship(run_dir: Path, models_dir: Path | None = None) -> Path:
    """Copy a run's ``best.*`` to ``models/LEARNER-SCENARIO.*`` (``-`` in the learner as ``_``):
    :func:`shipcourse.training.checkpoints.ship_policy`."""
    from agents.learned import MODELS_DIR

    from .checkpoints import ship_policy

    return ship_policy(run_dir, models_dir or MODELS_DIR)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description="Train a residual learner over the ZD law.")
    p.add_argument("--learner", required=True, choices=sorted(LEARNERS))
    p.add_argument("--scenario", default="paper")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--timesteps", type=int, default=None, help="decisions (default: config)")
    p.add_argument(
        "--eval-every",
        type=int,
        default=None,
        help="decisions between evaluations (rounded to whole PPO rollouts)",
    )
    p.add_argument("--config", default=None)
    p.add_argument("--out", default=None)
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out from its last checkpoint (to --timesteps, default: the "
        "config's budget)",
    )
    p.add_argument("--ship", action="store_true", help="copy best.* into models/ at the end")
    p.add_argument("--no-progress", action="store_true")
    args = p.parse_args(argv)
    if args.timesteps is not None and args.timesteps < 1:
        p.error(f"--timesteps={args.timesteps}: must be >= 1")
    out = Path(args.out or f"runs/{args.learner}-{args.scenario}-s{args.seed}")
    run = train(
        args.learner,
        args.scenario,
        args.seed,
        out,
        args.timesteps,
        args.eval_every,
        args.config,
        progress=not args.no_progress,
        resume=args.resume,
    )
    if args.ship:
        print(f"shipped {ship(out)}")
    print(f"done: {run['steps']} decisions in {run['wall_time_s']} s -> {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
