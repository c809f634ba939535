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

    def reset(self) -> None:
        """Start a new episode (clear internal state and stats)."""
        self.stats = {}

    @abstractmethod
    def act(self, observation: np.ndarray, info: dict[str, Any]) -> np.ndarray:
        """Return the action for this step, inside ``self.action_space``."""
