"""Library code behind ``train.py``: configs, environments, action maps, checkpoints, evaluation.

``train.py`` reads top to bottom as a script; the parts that the learned agent and the tests share
with it live here:

* :class:`ActionMap` / :class:`LearnerAction`: how a learner's action in [-1, 1] becomes the
  standard env action. Training may use a different parametrization (a power law that gives fine
  resolution near zero rudder, a reduced range, or rudder-rate commands); the learned agent applies
  the same map inside ``act``, computed from the observation and the scenario's constants only, so
  every agent is evaluated on the same env, ``dt`` and reward.
* :func:`load_config`: the RL Zoo-format YAML block for a scenario (falls back to ``default``).
* :func:`make_vec_env`: the vectorized, optionally normalized training env.
* :class:`ResumableCheckpoint`, :class:`HeldOutEval`: periodic checkpoints (model, replay buffer,
  normalization statistics, step count) and evaluation on held-out seeds, keeping the best model.
"""

from __future__ import annotations

import json
import math
import platform
import subprocess
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback
from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper

import ship_course_env
from ship_course_env._atomic import atomic_write_bytes, atomic_write_text, atomic_write_with
from ship_course_env.scenarios import RANDOM_SUFFIX, list_scenarios

ALGOS = ("ppo", "sac")
VEC_KINDS = ("dummy", "subproc", "native")
CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"
MODELS_DIR = Path(__file__).resolve().parent.parent / "models"
# Held-out evaluation seeds: training envs are seeded from the run seed (small integers), so
# these never coincide with a training episode's seed.
HELD_OUT_SEED = 1_000_003
# Index of the "last action" entry of the observation (see the env's observation table).
OBS_LAST_ACTION = 7


# ---- action parametrization -----------------------------------------------------------------
@dataclass(frozen=True)
class ActionMap:
    """Learner action ``a`` in [-1, 1] -> standard ``ShipCourse-v0`` action.

    ``mode="angle"``: ``scale * sign(a) |a|^power`` (``power > 1`` gives fine resolution near zero
    rudder and the full range at ``|a| = 1``; ``scale < 1`` shrinks the range).
    ``mode="rate"``: the learner commands a rudder rate ``a * rate`` (rad/s); the commanded angle
    is the previous command (``obs[7]``, the env's last action) plus ``a * rate * dt / rudder_max``.
    ``repeat=k``: the learner decides every ``k`` env steps and its action is held in between (the
    map is re-applied at every step, so a held rate keeps integrating); training sees one step of
    ``k`` with the summed reward, the agent on the standard env holds the action itself.
    Only the observation and scenario constants are used: no model quantity from ``info``.
    """

    mode: str = "angle"
    power: float = 1.0
    scale: float = 1.0
    rate: float = 1.0
    repeat: int = 1

    def __post_init__(self) -> None:
        if self.mode not in ("angle", "rate"):
            raise ValueError(f"action map mode={self.mode!r}: must be 'angle' or 'rate'")
        if not (math.isfinite(self.power) and 1.0 <= self.power <= 10.0):
            raise ValueError(f"action map power={self.power!r}: allowed range is [1, 10]")
        if not (math.isfinite(self.scale) and 0.0 < self.scale <= 1.0):
            raise ValueError(f"action map scale={self.scale!r}: allowed range is (0, 1]")
        if not (math.isfinite(self.rate) and self.rate > 0.0):
            raise ValueError(f"action map rate={self.rate!r}: must be a finite number > 0 (rad/s)")
        if isinstance(self.repeat, bool) or self.repeat != int(self.repeat) or self.repeat < 1:
            raise ValueError(f"action map repeat={self.repeat!r}: must be an integer >= 1")

    def to_env(
        self, action: np.ndarray, observation: np.ndarray, dt: float, rudder_max: float
    ) -> np.ndarray:
        """The standard env action (float32, the shape of ``action``) for learner ``action``.

        Works on one env (``action`` (1,), ``observation`` (8,)) and on a batch (``(n, 1)``,
        ``(n, 8)``).
        """
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0)
        if self.mode == "angle":
            out = self.scale * np.sign(a) * np.abs(a) ** self.power
        else:
            previous = np.asarray(observation, dtype=np.float64)[..., OBS_LAST_ACTION]
            out = previous.reshape(a.shape) + a * self.rate * dt / rudder_max
        return np.clip(out, -1.0, 1.0).astype(np.float32)


def scenario_constants(env: gym.Env) -> tuple[float, float]:
    """``(dt, rudder_max)`` of the (unwrapped) env's scenario: constants, not model quantities."""
    base = env.unwrapped
    return float(base.dt), float(base.scenario.rudder_max)


class LearnerAction(gym.Wrapper):
    """Training wrapper: the learner acts through an :class:`ActionMap` on the standard env.

    Usable from RL Zoo configs: ``env_wrapper: [{agents.training.LearnerAction: {power: 3}}]``.
    """

    def __init__(
        self,
        env: gym.Env,
        mode: str = "angle",
        power: float = 1.0,
        scale: float = 1.0,
        rate: float = 1.0,
        repeat: int = 1,
    ) -> None:
        super().__init__(env)
        self.action_map = ActionMap(
            mode=mode, power=float(power), scale=float(scale), rate=float(rate), repeat=repeat
        )
        self._dt, self._rudder_max = scenario_constants(env)
        self._obs: np.ndarray | None = None

    def reset(self, **kwargs: Any) -> tuple[np.ndarray, dict[str, Any]]:
        obs, info = self.env.reset(**kwargs)
        self._obs = obs
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        assert self._obs is not None, "reset() before step()"
        total = 0.0
        for _ in range(self.action_map.repeat):
            env_action = self.action_map.to_env(action, self._obs, self._dt, self._rudder_max)
            obs, reward, terminated, truncated, info = self.env.step(env_action)
            self._obs = obs
            total += float(reward)
            if terminated or truncated:
                break
        return obs, total, terminated, truncated, info


class VecLearnerAction(VecEnvWrapper):
    """:class:`LearnerAction` for a whole SB3 ``VecEnv`` (the native batched env)."""

    def __init__(self, venv: VecEnv, action_map: ActionMap) -> None:
        super().__init__(venv)
        if action_map.repeat != 1:
            raise ValueError("action map repeat > 1 needs --vec dummy or subproc (not native)")
        self.action_map = action_map
        self._dt = float(venv.get_attr("dt", [0])[0])
        self._rudder_max = float(venv.get_attr("scenario", [0])[0].rudder_max)
        self._obs: np.ndarray | None = None

    def reset(self) -> np.ndarray:
        self._obs = self.venv.reset()
        return self._obs

    def step_async(self, actions: np.ndarray) -> None:
        assert self._obs is not None, "reset() before step()"
        self.venv.step_async(self.action_map.to_env(actions, self._obs, self._dt, self._rudder_max))

    def step_wait(self):
        obs, rewards, dones, infos = self.venv.step_wait()
        self._obs = obs  # after an auto-reset: the new episode's first observation
        return obs, rewards, dones, infos


# ---- configuration --------------------------------------------------------------------------
def base_scenario(scenario: str) -> str:
    """``frigate-turns-random`` -> ``frigate-turns``."""
    return scenario.removesuffix(RANDOM_SUFFIX)


def check_choice(name: str, value: str, allowed: list[str] | tuple[str, ...]) -> None:
    """Raise ``ValueError`` naming ``name`` and the allowed values."""
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; valid: {', '.join(allowed)}")


def load_config(algo: str, scenario: str, path: str | Path | None = None) -> dict[str, Any]:
    """The RL Zoo-format hyperparameter block for ``scenario`` (its base name, else ``default``).

    Returns a copy; ``env_kwargs`` holds env overrides (``scenario`` is the training scenario).
    """
    import yaml

    check_choice("algorithm", algo, ALGOS)
    check_choice("scenario", scenario, list_scenarios())
    path = Path(path) if path is not None else CONFIG_DIR / f"{algo}.yml"
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"cannot read config {path}: {exc.strerror}") from None
    try:
        blocks = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"config {path} is not valid YAML: {exc}") from None
    if not isinstance(blocks, dict):
        raise ValueError(
            f"config {path}: expected a mapping of blocks, got {type(blocks).__name__}"
        )
    key = base_scenario(scenario)
    if key not in blocks:
        key = "default"
    if key not in blocks or not isinstance(blocks[key], dict):
        raise ValueError(f"config {path} has no block {base_scenario(scenario)!r} and no 'default'")
    block = json.loads(json.dumps(blocks[key]))  # deep copy of plain YAML data
    block["_block"] = key
    return block


def wrapper_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """Keyword arguments of the :class:`LearnerAction` wrapper named in ``config`` (or ``{}``)."""
    for entry in config.get("env_wrapper", []) or []:
        if isinstance(entry, dict):
            for name, kwargs in entry.items():
                if name.endswith("LearnerAction"):
                    return dict(kwargs or {})
        elif isinstance(entry, str) and entry.endswith("LearnerAction"):
            return {}
    return {}


def normalize_kwargs(config: dict[str, Any]) -> dict[str, Any] | None:
    """VecNormalize keyword arguments from the RL Zoo ``normalize`` entry (None: no normalization)."""
    value = config.get("normalize", False)
    if value is True:
        return {}
    if not value:
        return None
    if isinstance(value, str):
        import ast

        value = ast.literal_eval(value)
    if not isinstance(value, dict):
        raise ValueError(
            f"normalize={value!r}: must be true/false or a dict of VecNormalize kwargs"
        )
    return dict(value)


def model_kwargs(config: dict[str, Any]) -> dict[str, Any]:
    """The SB3 constructor arguments of a config block (RL Zoo keys that are not SB3's removed)."""
    from rl_zoo3.utils import linear_schedule

    skip = {
        "n_timesteps",
        "n_envs",
        "normalize",
        "env_wrapper",
        "env_kwargs",
        "policy",
        "_block",
        "callback",
        "frame_stack",
    }
    kwargs = {k: v for k, v in config.items() if k not in skip}
    for key in ("learning_rate", "clip_range"):
        value = kwargs.get(key)
        if isinstance(value, str) and value.startswith("lin_"):
            kwargs[key] = linear_schedule(float(value[4:]))
    if isinstance(kwargs.get("policy_kwargs"), str):
        import torch.nn as nn  # policy_kwargs strings may name activations (RL Zoo style)

        kwargs["policy_kwargs"] = eval(kwargs["policy_kwargs"], {"nn": nn, "dict": dict})
    if isinstance(kwargs.get("train_freq"), list):
        kwargs["train_freq"] = tuple(kwargs["train_freq"])
    return kwargs


# ---- environments ---------------------------------------------------------------------------
def env_factory(
    scenario: str, env_kwargs: dict[str, Any], action: dict[str, Any], seed: int
) -> Callable[[], gym.Env]:
    """A thunk building one monitored training env (seeded on its first reset by SB3)."""

    def thunk() -> gym.Env:
        from stable_baselines3.common.monitor import Monitor

        env = gym.make(ship_course_env.ENV_ID, scenario=scenario, **env_kwargs)
        env = LearnerAction(env, **action)
        env.reset(seed=seed)
        env.action_space.seed(seed)
        return Monitor(env)

    return thunk


def make_vec_env(
    scenario: str,
    n_envs: int,
    seed: int,
    vec: str,
    env_kwargs: dict[str, Any],
    action: dict[str, Any],
):
    """``n_envs`` training envs (env ``i`` seeded ``seed + i``) in the chosen vector env."""
    from stable_baselines3.common.vec_env import DummyVecEnv, SubprocVecEnv

    check_choice("vector env", vec, VEC_KINDS)
    if vec == "native":
        try:
            from ship_course_env.sb3 import make_sb3_vec_env
        except ImportError:
            raise ValueError(
                "--vec native needs ship_course_env.sb3 (the batched vector env's SB3 adapter), "
                "which is not available in this checkout; use --vec dummy or --vec subproc"
            ) from None
        native = make_sb3_vec_env(scenario, n_envs=n_envs, seed=seed, **env_kwargs)
        return VecLearnerAction(native, ActionMap(**action))
    thunks = [env_factory(scenario, env_kwargs, action, seed + i) for i in range(n_envs)]
    if vec == "subproc" and n_envs > 1:
        return SubprocVecEnv(thunks)
    return DummyVecEnv(thunks)


# ---- evaluation -----------------------------------------------------------------------------
def policy_decision(model: Any, obs_rms: Any, obs: np.ndarray) -> np.ndarray:
    """The deterministic learner action for one raw observation (normalized if trained so)."""
    x = normalize_obs(obs, obs_rms) if obs_rms is not None else obs
    learner_action, _ = model.predict(x, deterministic=True)
    return learner_action


def normalize_obs(
    obs: np.ndarray, obs_rms: Any, clip: float = 10.0, epsilon: float = 1e-8
) -> np.ndarray:
    """VecNormalize's observation transform, applied to one raw observation."""
    z = (obs - obs_rms.mean) / np.sqrt(obs_rms.var + epsilon)
    return np.clip(z, -clip, clip).astype(np.float32)


def run_episode(
    model: Any, obs_rms: Any, action_map: ActionMap, env: gym.Env, seed: int
) -> dict[str, float]:
    """Return, length, crash flag and RMS heading error of one episode on the standard env."""
    dt, rudder_max = scenario_constants(env)
    obs, info = env.reset(seed=seed)
    total, steps, sq = 0.0, 0, 0.0
    learner_action = None
    while True:
        if steps % action_map.repeat == 0:
            learner_action = policy_decision(model, obs_rms, obs)
        action = action_map.to_env(learner_action, obs, dt, rudder_max)
        obs, reward, terminated, truncated, info = env.step(action)
        total += reward
        steps += 1
        sq += info["error_true"] ** 2
        if terminated or truncated:
            break
    return {
        "return": total,
        "length": steps,
        "crashed": float(info["crashed"]),
        "rms_error": math.sqrt(sq / steps),
        "t_end": info["t"],
    }


def evaluate(
    model: Any,
    obs_rms: Any,
    action_map: ActionMap,
    scenario: str,
    n_random: int,
    env_kwargs: dict[str, Any] | None = None,
) -> dict[str, float]:
    """Metrics on the canonical scenario (one episode: it is deterministic) and on ``n_random``
    held-out seeds of its randomized variant, with the standard action space and reward.

    ``env_kwargs`` change the task for every agent alike (``train.py --env``); a config's
    training-only curriculum overrides never reach the evaluation.
    """
    env_kwargs = dict(env_kwargs or {})
    base = base_scenario(scenario)
    out: dict[str, float] = {}
    for label, name, seeds in (
        ("canonical", base, [HELD_OUT_SEED]),
        ("random", base + RANDOM_SUFFIX, [HELD_OUT_SEED + 1 + i for i in range(n_random)]),
    ):
        if not seeds:
            continue
        env = gym.make(ship_course_env.ENV_ID, scenario=name, **env_kwargs)
        runs = [run_episode(model, obs_rms, action_map, env, s) for s in seeds]
        env.close()
        for key in ("return", "length", "crashed", "rms_error"):
            out[f"{label}/{key}"] = float(np.mean([r[key] for r in runs]))
        out[f"{label}/min_return"] = float(np.min([r["return"] for r in runs]))
    return out


def eval_score(metrics: dict[str, float]) -> float:
    """One number to pick the best model: the mean of canonical and randomized returns."""
    values = [v for k, v in metrics.items() if k.endswith("/return")]
    return float(np.mean(values)) if values else -math.inf


# ---- files ----------------------------------------------------------------------------------
def atomic_save(save: Callable[[str], None], path: str | Path) -> None:
    """Atomically produce ``path`` with a library ``save(filename)`` (keeps the file's suffix, so
    SB3 does not append ``.zip`` to the temporary name)."""
    atomic_write_with(path, save, suffix=Path(path).suffix)


def save_policy(model: Any, vecnorm: Any, stem: Path, metadata: dict[str, Any]) -> None:
    """Write ``stem.zip`` (SB3 model), ``stem.vecnormalize.pkl`` (if any) and ``stem.json``."""
    atomic_save(model.save, stem.with_suffix(".zip"))
    norm_path = stem.with_name(stem.name + ".vecnormalize.pkl")
    if vecnorm is not None:
        atomic_save(vecnorm.save, norm_path)
    metadata = dict(metadata, normalization=norm_path.name if vecnorm is not None else None)
    atomic_write_text(stem.with_suffix(".json"), json.dumps(metadata, indent=2, default=str) + "\n")


def package_versions() -> dict[str, str]:
    """Versions of the packages a result depends on."""
    from importlib.metadata import PackageNotFoundError, version

    out = {"python": platform.python_version()}
    for name in (
        "shipcourse",
        "gymnasium",
        "stable-baselines3",
        "torch",
        "numpy",
        "numba",
        "rl_zoo3",
    ):
        try:
            out[name] = version(name)
        except PackageNotFoundError:
            out[name] = "not installed"
    return out


def git_commit() -> str:
    """The checkout's commit (with ``-dirty`` if it has local changes), or ``unknown``."""
    root = Path(__file__).resolve().parent.parent
    try:
        sha = subprocess.run(
            ["git", "rev-parse", "HEAD"],
            cwd=root,
            capture_output=True,
            text=True,
            check=True,
            timeout=10,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no"],
            cwd=root,
            capture_output=True,
            text=True,
            timeout=10,
        ).stdout
        return sha + ("-dirty" if dirty.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


# ---- callbacks ------------------------------------------------------------------------------
class ResumableCheckpoint(BaseCallback):
    """Every ``every`` steps: model, SAC replay buffer, VecNormalize stats and a state JSON with the
    step count (and wall time, best held-out score), so ``train.py --resume`` continues to the
    same total."""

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

    def save(self) -> None:
        """Write the checkpoint now (every file atomically, the state JSON last)."""
        self._last = self.num_timesteps
        self.directory.mkdir(parents=True, exist_ok=True)
        model = self.model
        atomic_save(model.save, self.directory / "last_model.zip")
        if hasattr(model, "replay_buffer") and model.replay_buffer is not None:
            atomic_save(model.save_replay_buffer, self.directory / "last_replay_buffer.pkl")
        vecnorm = model.get_vec_normalize_env()
        if vecnorm is not None:
            atomic_save(vecnorm.save, self.directory / "last_vecnormalize.pkl")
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
            )
        atomic_write_text(self.directory / "state.json", json.dumps(state, indent=2) + "\n")


class HeldOutEval(BaseCallback):
    """Every ``every`` steps, evaluate the deterministic policy on held-out seeds of the canonical
    and randomized variants (standard env, via the action map) and keep the best as ``best.*``."""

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
    ) -> None:
        super().__init__(verbose=verbose)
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

    def _on_training_start(self) -> None:
        self._last = self.num_timesteps  # a resumed run counts from its checkpoint

    def _on_step(self) -> bool:
        if self.num_timesteps - self._last >= self.every:
            self.run()
        return True

    def run(self) -> dict[str, float]:
        """Evaluate now; save ``best.*`` if the score improved."""
        self._last = self.num_timesteps
        vecnorm = self.model.get_vec_normalize_env()
        obs_rms = vecnorm.obs_rms if vecnorm is not None and vecnorm.norm_obs else None
        metrics = evaluate(
            self.model, obs_rms, self.action_map, self.scenario, self.n_random, self.task_kwargs
        )
        metrics["timesteps"] = float(self.num_timesteps)
        self.last_metrics = metrics
        self.history.append(metrics)
        for key, value in metrics.items():
            self.logger.record(f"heldout/{key}", value)
        score = eval_score(metrics)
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
                selected="best held-out score (mean of canonical and randomized return)",
            )
            save_policy(self.model, vecnorm, self.out / "best", meta)
        return metrics


def policy_metadata(
    algo: str, scenario: str, action_map: ActionMap, config: dict[str, Any], seed: int
) -> dict[str, Any]:
    """The metadata every saved policy carries (the agent reads ``action_map`` and ``algo``)."""
    return {
        "algo": algo,
        "scenario": base_scenario(scenario),
        "train_scenario": config.get("env_kwargs", {}).get("scenario", scenario),
        "action_map": asdict(action_map),
        "config": config,
        "seed": seed,
        "versions": package_versions(),
        "git_commit": git_commit(),
    }


def ship_policy(
    run_dir: str | Path, models_dir: str | Path = MODELS_DIR, notes: dict[str, Any] | None = None
) -> Path:
    """Copy a run's ``best.*`` policy to ``models_dir/ALGO-SCENARIO.*`` (what ``make_agent``
    loads by default), adding the run's totals (steps, wall time, stages, evaluation history)
    and ``notes`` to its metadata. Returns the shipped ``.zip`` path."""
    run_dir, models_dir = Path(run_dir), Path(models_dir)
    meta = json.loads((run_dir / "best.json").read_text())
    run = json.loads((run_dir / "metadata.json").read_text())
    stem = models_dir / f"{meta['algo']}-{meta['scenario']}"
    if "wall_time_s" not in meta:  # runs from before best.json recorded it
        meta["wall_time_s"] = run.get("wall_time_s")
        meta["wall_time_note"] = "wall time of the whole run; the best was reached at 'steps'"
    meta.update(
        run_steps=run.get("steps"),
        run_wall_time_s=run.get("wall_time_s"),
        stages=run.get("stages", meta.get("stages")),
        eval_history=run.get("eval_history"),
        **(notes or {}),
    )
    atomic_write_bytes(stem.with_suffix(".zip"), (run_dir / "best.zip").read_bytes())
    norm = run_dir / "best.vecnormalize.pkl"
    if meta.get("normalization") and norm.exists():
        atomic_write_bytes(stem.with_name(stem.name + ".vecnormalize.pkl"), norm.read_bytes())
    atomic_write_text(stem.with_suffix(".json"), json.dumps(meta, indent=2, default=str) + "\n")
    return stem.with_suffix(".zip")
