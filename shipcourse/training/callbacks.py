"""SB3 callbacks of a training run: resumable checkpoints and held-out evaluation."""

from __future__ import annotations

import json
import math
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from stable_baselines3.common.callbacks import BaseCallback

from agents.action_map import ActionMap
from agents.policy_metadata import ObsNormalization
from shipcourse.util.atomic import atomic_write_text, real_subdir

from . import run_state
from .checkpoints import atomic_save, save_policy
from .evaluation import eval_score, evaluate


class ResumableCheckpoint(BaseCallback):
    """Every ``every`` steps: model, SAC replay buffer, VecNormalize stats, the run state (random
    generators, envs mid-episode: :mod:`.run_state`) and a state JSON with the step count (and
    wall time, best held-out score), so ``train.py --resume`` continues to the same total, with
    the same actions as an uninterrupted run."""

    def __init__(
        self,
        directory: Path,
        every: int,
        state: dict[str, Any],
        started: float,
        prior_wall: float = 0.0,
    ) -> None:
        super().__init__()
        self.directory, self.every, self.state = Path(directory), int(every), state
        self.started, self.prior_wall = started, prior_wall
        self.evaluator: HeldOutEval | None = None
        #: The training envs' description (vec kind, scenario, ...): a resume restores the run
        #: state only into the same envs.
        self.env_spec: dict[str, Any] | None = None
        self._last = 0

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps  # a resumed run counts from its checkpoint

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        # Between rollouts the model has trained on everything collected and (SAC) the replay
        # buffer holds every transition counted in num_timesteps: a consistent point to resume.
        if self.num_timesteps - self._last >= self.every:
            self.save()

    def save(self, exact: bool = True) -> None:
        """Write the checkpoint now (every file atomically, the state JSON last).

        ``exact=False`` (an interrupt, possibly mid-rollout or mid-update): no run state, so a
        resume starts new episodes instead of continuing from a half-done step."""
        self._last = self.num_timesteps
        real_subdir(self.directory.parent, self.directory.name)  # never a pre-placed symlink
        model = self.model
        atomic_save(model.save, self.directory / "last_model.zip")
        if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
            atomic_save(model.save_replay_buffer, self.directory / "last_replay_buffer.pkl")
        vecnorm = model.get_vec_normalize_env()
        if vecnorm is not None:
            atomic_save(vecnorm.save, self.directory / "last_vecnormalize.pkl")
        run_file = self.directory / run_state.FILE
        written = False
        if exact:
            meta = {"num_timesteps": int(self.num_timesteps), "env": self.env_spec}
            try:
                run_state.save(model, run_file, meta)
                written = True
            except run_state.NotCapturable:  # e.g. --vec subproc: a resume starts new episodes
                pass
        if not written:
            run_file.unlink(missing_ok=True)  # an older one would not match this checkpoint
        state = dict(
            self.state,
            num_timesteps=int(self.num_timesteps),
            wall_time=self.prior_wall + time.time() - self.started,
        )
        if self.evaluator is not None:
            best = self.evaluator.best_score
            state.update(
                best_score=best if math.isfinite(best) else None,
                eval_history=self.evaluator.history,
                last_eval_step=int(self.evaluator._last),
            )
        atomic_write_text(self.directory / "state.json", json.dumps(state, indent=2) + "\n")


#: Why ``best.*`` of a plain learner is the policy it is.
SELECTED = (
    "best held-out score (mean return, randomized, perturbed and phi0-corner episodes; any crash "
    "there ranks below every crash-free checkpoint)"
)


class HeldOutEval(BaseCallback):
    """Every ``every`` steps, evaluate the deterministic policy on held-out seeds of the canonical
    and randomized variants (standard env, via the action map) and keep the best as ``best.*``.

    ``evaluate_fn(model)`` replaces that evaluation (a residual learner runs its own agent on
    held-out perturbed episodes) and ``score_fn(metrics)`` the score that selects; both keep the
    schedule, the history, the checkpointed state and ``best.*`` of the plain learners.
    """

    def __init__(
        self,
        out: Path,
        every: int,
        scenario: str,
        n_random: int,
        action_map: ActionMap,
        metadata: dict[str, Any],
        task_kwargs: dict[str, Any] | None = None,
        best_score: float = -math.inf,
        history: list[dict[str, float]] | None = None,
        verbose: int = 0,
        wall_clock: Callable[[], float] | None = None,
        rollout: int = 0,
        last_step: int | None = None,
        evaluate_fn: Callable[[Any], dict[str, float]] | None = None,
        score_fn: Callable[[dict[str, float]], float] = eval_score,
        selected: str = SELECTED,
    ) -> None:
        super().__init__(verbose=verbose)
        self.evaluate_fn, self.score_fn, self.selected = evaluate_fn, score_fn, selected
        #: The step of the last evaluation of a resumed run (its schedule continues from there).
        self.last_step = last_step
        #: Steps per rollout of an on-policy learner (0: off-policy, evaluate on the step).
        self.rollout = int(rollout)
        self.wall_clock = wall_clock or (lambda: float("nan"))
        self.out, self.every, self.scenario, self.n_random = (
            Path(out),
            int(every),
            scenario,
            n_random,
        )
        self.task_kwargs = dict(task_kwargs or {})
        self.action_map, self.metadata = action_map, metadata
        self.best_score = best_score
        self.history: list[dict[str, float]] = history if history is not None else []
        self._last = 0
        self.last_metrics: dict[str, float] = {}
        #: Evaluate once before the first update (a warm-started run's cloned policy competes).
        self.evaluate_at_start = False

    def _on_training_start(self) -> None:
        # A resumed run evaluates at the steps an uninterrupted one would (older checkpoints,
        # without the last evaluation's step: counted from the checkpoint).
        self._last = self.num_timesteps if self.last_step is None else self.last_step
        if self.evaluate_at_start and self.num_timesteps == 0:
            self.run()

    def _on_step(self) -> bool:
        if not self.rollout and self.num_timesteps - self._last >= self.every:
            self.run()
        return True

    def _on_rollout_start(self) -> None:
        # On-policy learners change only between rollouts: evaluate right after an update, so no
        # two evaluations see the same model (``every`` is a whole number of rollouts).
        if self.rollout and self.num_timesteps - self._last >= self.every:
            self.run()

    def run(self) -> dict[str, float]:
        """Evaluate now; save ``best.*`` if the score improved."""
        self._last = self.num_timesteps
        vecnorm = self.model.get_vec_normalize_env()
        obs_rms = None
        if vecnorm is not None and vecnorm.norm_obs:  # the training env's own clip and epsilon
            rms = vecnorm.obs_rms
            obs_rms = ObsNormalization(rms.mean, rms.var, vecnorm.clip_obs, vecnorm.epsilon)
        if self.evaluate_fn is not None:
            metrics = self.evaluate_fn(self.model)
        else:
            metrics = evaluate(
                self.model, obs_rms, self.action_map, self.scenario, self.n_random, self.task_kwargs
            )
        metrics["timesteps"] = float(self.num_timesteps)
        self.last_metrics = metrics
        self.history.append(metrics)
        for key, value in metrics.items():
            self.logger.record(f"heldout/{key}", value)
        score = self.score_fn(metrics)
        if self.verbose:
            print(
                f"[eval] step {self.num_timesteps}: "
                + ", ".join(f"{k}={v:.4g}" for k, v in metrics.items() if k != "timesteps"),
                flush=True,
            )
        if score > self.best_score:
            self.best_score = score
            meta = dict(
                self.metadata,
                steps=int(self.num_timesteps),
                wall_time_s=round(self.wall_clock(), 1),
                eval=metrics,
                selected=self.selected,
            )
            save_policy(self.model, vecnorm, self.out / "best", meta)
        return metrics
