"""The one agent interface every controller and learned policy implements.

An agent is built for an env (``Agent(env, **params)``), ``reset()`` starts an episode and
``act(observation, info)`` returns an action in the env's action space. Scripted, model-based
agents read the model quantities from ``info`` (the keys ``ShipCourseEnv`` documents); learned
agents read only the observation.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import gymnasium as gym
import numpy as np


class Agent(ABC):
    """Base class: ``reset()`` then ``act(observation, info)`` once per env step."""

    #: Registry name (set by subclasses).
    name: str = ""
    #: True when the agent reads model quantities from ``info`` (not only the observation).
    uses_model: bool = False

    def __init__(self, env: gym.Env) -> None:
        self.action_space = env.action_space
        self.stats: dict[str, float] = {}
        # Rudder-angle agents also drive the env's rate mode: they command the rate that brings
        # the rudder to the wanted angle by the end of the interval.
        scenario = getattr(env.unwrapped, "scenario", None)
        self._rate_mode = getattr(scenario, "action_mode", "angle") == "rate"
        if self._rate_mode:
            self._rate_per_action = float(env.unwrapped.dt) * min(
                scenario.rate_action_scale, scenario.rudder_rate_max
            )

    def rudder_to_action(self, mu: float, info: dict[str, Any]) -> float:
        """The (unclipped) action that commands rudder angle ``mu`` (rad) in the env's mode.

        Angle mode: ``mu / rudder_max``. Rate mode: ``(mu - rudder) / (dt * rate scale)``, the rate
        that reaches ``mu`` at the end of the control interval.
        """
        if self._rate_mode:
            return (mu - info["rudder"]) / self._rate_per_action
        return mu / info["rudder_max"]

    def reset(self) -> None:
        """Start a new episode (clear internal state and stats)."""
        self.stats = {}

    @abstractmethod
    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Return the action for this step, inside ``self.action_space``."""
