"""Learned policies (PPO, SAC from stable-baselines3) as agents of the common interface.

A saved policy is two files with one stem: ``STEM.zip`` (the SB3 archive) and ``STEM.json``
(its metadata: algorithm, scenario, shapes, action map, network, observation normalization
statistics, training run); they load without unpickling anything (:mod:`agents.policy_file`,
``docs/security.md``). ``models/`` ships ``ALGO-SCENARIO.*`` for the scenarios
listed by :func:`shipped_policies`; ``make_agent("ppo", env)`` picks the one for the env's
scenario and ``make_agent("ppo", env, path=...)`` loads another (``.zip`` or stem).

The agent sees only the observation (with ``observation_history = k`` in its metadata, the last
``k`` observations as :mod:`agents.observation_history` writes them). Its action goes through the same :class:`ActionMap` as in
training, computed from the observation and the scenario constants ``dt`` and ``rudder_max``,
so it acts on the standard env with the standard action space like every other agent.
"""

from __future__ import annotations

import dataclasses
import importlib.resources
import os
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from ship_course_env.contracts import OBS_BOUND
from ship_course_env.scenarios import scenario_family

from .action_map import ActionMap, scenario_constants
from .actor import NumpyActor, actor_from_sb3, angle_map
from .base import Agent
from .observation_history import ObservationHistory
from .policy_file import (
    ObsNormalization,
    archive_policy_kwargs,
    build_policy,
    check_action_map,
    check_against_env,
    check_normalization,
    parse_flag,
    policy_files,
    policy_kwargs_from_plain,
    read_metadata,
    read_sb3_archive,
    recorded_shapes,
    refuse_pickles,
)


def _models_dir() -> Path:
    """The shipped policies: ``$SHIPCOURSE_MODELS_DIR`` if set, else the installed package data
    ``agents.models`` (the repository's ``models/`` folder)."""
    override = os.environ.get("SHIPCOURSE_MODELS_DIR")
    if override:
        return Path(override)
    return Path(str(importlib.resources.files("agents.models")))


#: Where ``make_agent("ppo", env)`` looks for ``ppo-SCENARIO.*`` (see :func:`_models_dir`).
MODELS_DIR = _models_dir()


def normalize_obs(
    obs: np.ndarray, obs_rms: Any, clip: float = 10.0, epsilon: float = 1e-8
) -> np.ndarray:
    """VecNormalize's observation transform, applied to one raw observation."""
    z = (obs - obs_rms.mean) / np.sqrt(obs_rms.var + epsilon)
    return np.clip(z, -clip, clip).astype(np.float32)


def shipped_policies(directory: Path = MODELS_DIR) -> dict[str, list[str]]:
    """Algorithm (``ppo``, ``sac``) -> scenarios with a shipped plain policy in ``directory``
    (the residual learners' ``ppo_residual-*`` files are :mod:`agents.residual`'s)."""
    out: dict[str, list[str]] = {}
    for meta in sorted(directory.glob("*.json")):
        algo, _, scenario = meta.stem.partition("-")
        if algo in ("ppo", "sac") and (directory / f"{meta.stem}.zip").exists():
            out.setdefault(algo, []).append(scenario)
    return out


def policy_path(algo: str, env: gym.Env, directory: Path = MODELS_DIR) -> Path:
    """The shipped policy file ``ALGO-SCENARIO.zip`` for ``env``'s scenario (``NAME-random`` uses
    ``NAME``'s); ``algo`` is the file stem's first part (``ppo``, ``ppo_residual``, ...)."""
    scenario = scenario_family(env.unwrapped.scenario.name)
    path = directory / f"{algo}-{scenario}.zip"
    if not path.exists():
        have = sorted(p.stem.partition("-")[2] for p in directory.glob(f"{algo}-*.zip"))
        # The shipped folder is named as in the repository, not by this machine's path.
        where = f"models/{path.name}" if directory == MODELS_DIR else str(path)
        learner = algo.replace("_", "-")
        how = (
            f"python train.py --algo {algo} --scenario {scenario}"
            if algo in ("ppo", "sac")
            else f"python -m shipcourse.training.residual --learner {learner} --scenario {scenario}"
        )
        raise FileNotFoundError(
            f"no shipped {learner} policy for scenario {scenario!r}: {where} does not exist "
            f"(shipped for: {', '.join(have) or 'none'}); train one with '{how}' and pass path=..."
        )
    return path


def load_policy(
    path: str | Path,
    algo: str,
    env: gym.Env | None = None,
    *,
    allow_off_scenario: bool = False,
) -> tuple[Any, ObsNormalization | None, ActionMap, dict[str, Any]]:
    """Load ``(policy, normalization or None, action map, metadata)`` without unpickling.

    ``policy`` is the torch policy (``predict`` like an SB3 model); see :mod:`agents.policy_file`
    for the format. With ``env``, the metadata is checked against it (scenario family, shapes,
    action mode); ``allow_off_scenario`` lets a policy run on another scenario family on purpose
    (the metadata then records it under ``off_scenario``). Raises ``FileNotFoundError`` for a
    missing file and ``ValueError`` naming the file for a corrupt, unsafe or mismatched one.
    """
    from gymnasium import spaces

    zip_path, meta_path = policy_files(path)
    for p in (zip_path, meta_path):
        if not p.exists():
            raise FileNotFoundError(f"learned policy file {p} does not exist")
    refuse_pickles(zip_path)
    meta = read_metadata(meta_path)
    try:
        action_map = ActionMap(**meta["action_map"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ValueError(f"policy metadata {meta_path}: bad or missing action_map: {exc}") from None
    if meta.get("algo") != algo:
        raise ValueError(f"{zip_path} holds a {meta.get('algo')!r} policy, not {algo!r}")
    check_action_map(meta, action_map, meta_path)
    archive = read_sb3_archive(zip_path)
    obs_shape, act_shape = recorded_shapes(meta, archive.data, meta_path, zip_path)
    if env is not None:
        meta = check_against_env(meta, obs_shape, act_shape, env, meta_path, allow_off_scenario)
    norm = check_normalization(meta.get("normalization"), obs_shape, str(meta_path))
    kwargs = meta.get("policy_kwargs", archive_policy_kwargs(archive.data))
    policy = build_policy(
        algo,
        spaces.Box(-OBS_BOUND, OBS_BOUND, shape=obs_shape, dtype=np.float32),
        spaces.Box(-1.0, 1.0, shape=act_shape, dtype=np.float32),
        policy_kwargs_from_plain(kwargs, str(meta_path)),
        archive.state_dict,
        bool(archive.data.get("use_sde", False)),
        zip_path,
    )
    obs_norm = ObsNormalization(**norm) if norm is not None else None
    return policy, obs_norm, action_map, meta


_ANGLE_MAP_FIELDS = {"mode", "power", "scale", "rate", "repeat"}


class LearnedAgent(Agent):
    """A trained SB3 policy acting deterministically on the observation only."""

    uses_model = False
    learned = True
    supports_batch = True
    algo = ""

    def __init__(
        self, env: gym.Env, path: str | Path | None = None, allow_off_scenario: bool = False
    ) -> None:
        super().__init__(env)
        self.path = Path(path) if path is not None else policy_path(self.algo, env)
        self.model, self.obs_rms, self.action_map, self.metadata = load_policy(
            self.path,
            self.algo,
            env,
            allow_off_scenario=parse_flag(allow_off_scenario, "allow_off_scenario"),
        )
        self._bind(env)

    @classmethod
    def from_model(
        cls, env: gym.Env, model: Any, obs_rms: Any, action_map: ActionMap
    ) -> LearnedAgent:
        """An agent around a policy in memory (training's held-out evaluation)."""
        agent = cls.__new__(cls)
        Agent.__init__(agent, env)
        agent.path, agent.metadata = None, {}
        agent.model, agent.obs_rms, agent.action_map = model, obs_rms, action_map
        agent._bind(env)
        return agent

    def _bind(self, env: gym.Env) -> None:
        self.dt, self.rudder_max = scenario_constants(env)
        space = self.model.observation_space
        base = env.unwrapped
        single = base.single_observation_space if self.batched else env.observation_space
        # A policy reading k observations has k times the env's entries (the depth is its
        # metadata's observation_history, which the loader checks against the shapes).
        width = int(np.prod(single.shape))
        size = int(np.prod(space.shape))
        if len(space.shape) != 1 or size % width or size < width:
            raise ValueError(
                f"{self.path}: policy observation shape {space.shape} does not match "
                f"the env's {single.shape} (nor a history of it)"
            )
        self.history = (
            ObservationHistory(self.num_envs, size // width, width, self.dt)
            if size > width
            else None
        )
        self.reset()
        # One forward pass of the actor per step for the whole batch (no model.predict); an
        # architecture the array actor does not cover falls back to predict.
        try:
            self.actor: NumpyActor | None = actor_from_sb3(self.model)
        except ValueError:
            self.actor = None
        # The compiled angle map stands in for ActionMap.to_env only for the map it was written
        # from (these fields, angle mode).
        fields = {f.name for f in dataclasses.fields(self.action_map)}
        self._fast_angle = self.action_map.mode == "angle" and fields == _ANGLE_MAP_FIELDS
        low = np.asarray(self.model.action_space.low, dtype=np.float64)
        high = np.asarray(self.model.action_space.high, dtype=np.float64)
        self._unit_box = bool(np.all(low == -1.0) and np.all(high == 1.0))
        self._low, self._high = low, high

    def decide(self, observation: np.ndarray) -> np.ndarray:
        """The deterministic learner actions ``(n, act)`` for raw observations ``(n, obs)``."""
        x = observation
        if self.obs_rms is not None:  # the policy's own clip and epsilon (VecNormalize's)
            clip = getattr(self.obs_rms, "clip_obs", 10.0)
            x = normalize_obs(
                observation, self.obs_rms, clip, getattr(self.obs_rms, "epsilon", 1e-8)
            )
        if self.actor is None:
            return np.asarray(self.model.predict(x, deterministic=True)[0], dtype=np.float64)
        a = self.actor(x)
        if self._unit_box:
            return a
        if self.actor.squash:  # SB3 unscales a squashed action from [-1, 1] to the box
            return self._low + 0.5 * (a + 1.0) * (self._high - self._low)
        return np.clip(a, self._low, self._high)

    def reset(self) -> None:
        """Start an episode: the next ``act`` takes a fresh policy decision."""
        super().reset()
        self._steps = 0
        self._held: np.ndarray | None = None
        if getattr(self, "history", None) is not None:
            self.history.restart()

    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Policy action on the (normalized) observation, mapped to the standard action space.

        With ``repeat = k`` in the action map the policy decides every ``k``-th call and the
        decision is held in between, as in training. Batched: ``(n, 8)`` observations, one
        forward pass for all ships, ``(n, 1)`` actions.
        """
        obs = np.asarray(observation, dtype=np.float32).reshape(self.num_envs, -1)
        seen = obs if self.history is None else self.history.push(obs)
        if self._held is None or self._steps % self.action_map.repeat == 0:
            self._held = self.decide(seen)
        self._steps += 1
        if self._fast_angle:  # the same map in one compiled pass (to_env costs ~30 us a call)
            out = np.empty(self._held.shape, dtype=np.float32)
            angle_map(self._held, self.action_map.scale, self.action_map.power, out)
            return self._shape(out)
        return self._shape(self.action_map.to_env(self._held, obs, self.dt, self.rudder_max))


class PPOAgent(LearnedAgent):
    """PPO policy (stable-baselines3) trained by train.py."""

    name = "ppo"
    algo = "ppo"


class SACAgent(LearnedAgent):
    """SAC policy (stable-baselines3) trained by train.py."""

    name = "sac"
    algo = "sac"


LEARNED_AGENTS: dict[str, type[LearnedAgent]] = {"ppo": PPOAgent, "sac": SACAgent}
