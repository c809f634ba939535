"""How a learner's action in [-1, 1] becomes the standard ``ShipCourse-v0`` action.

Training and loading both import this module: a policy acts on the evaluation env through the
same map it was trained with, computed from the observation and the scenario's constants only.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

# Index of the "last action" entry of the observation (see the env's observation table).
OBS_LAST_ACTION = 7
# Index of the "phi0 / max phi0" entry, and the smallest value the accel map divides by.
OBS_PHI0 = 5
PHI0_FRACTION_FLOOR = 1e-3
# Index of the "applied rudder / rudder_max" entry (the jerk map's starting point).
OBS_RUDDER = 6
MODES = ("angle", "rate", "accel", "jerk")


@dataclass(frozen=True)
class ActionMap:
    """Learner action ``a`` in [-1, 1] -> standard ``ShipCourse-v0`` action.

    ``mode="angle"``: ``scale * sign(a) |a|^power`` (``power > 1`` gives fine resolution near zero
    rudder and the full range at ``|a| = 1``; ``scale < 1`` shrinks the range).
    ``mode="rate"``: the learner commands a rudder rate ``a * rate`` (rad/s); the commanded angle
    is the previous command (``obs[7]``, the env's last action) plus ``a * rate * dt / rudder_max``.
    ``mode="accel"``: a yaw-acceleration command, ``scale * sign(a) |a|^power / obs[5]``
    (``obs[5] = phi0 / max phi0``, floored at ``PHI0_FRACTION_FLOOR``): the same action gives the
    same yaw acceleration ``scale * max phi0 * rudder_max * a`` at every ``phi0``, where an angle
    command's effect varies 200-fold on the paper case.
    ``mode="jerk"``: a change of the yaw acceleration, ``obs[6] + scale sign(a) |a|^power /
    obs[5]`` (the applied rudder moved by that much): the yaw acceleration changes by
    ``scale * max phi0 * rudder_max * a`` in one step, so a policy holding its acceleration
    outputs 0 (the increment form of time-delay control; starting from the applied rudder, a
    saturated rudder does not wind up).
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
        if self.mode not in MODES:
            raise ValueError(f"action map mode={self.mode!r}: must be one of {MODES}")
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
        # np.minimum/np.maximum, not np.clip: the same numbers (NaN included) at a third of the
        # cost on one env's (1,) action, which a learned agent converts every step.
        a = np.minimum(np.maximum(np.asarray(action, dtype=np.float64), -1.0), 1.0)
        if self.mode == "angle":
            out = self.scale * np.sign(a) * np.abs(a) ** self.power
        elif self.mode in ("accel", "jerk"):
            obs = np.asarray(observation, dtype=np.float64)
            frac = obs[..., OBS_PHI0].reshape(a.shape)
            denom = np.copysign(np.maximum(np.abs(frac), PHI0_FRACTION_FLOOR), frac)
            out = self.scale * np.sign(a) * np.abs(a) ** self.power / denom
            if self.mode == "jerk":
                out = out + obs[..., OBS_RUDDER].reshape(a.shape)
        else:
            previous = np.asarray(observation, dtype=np.float64)[..., OBS_LAST_ACTION]
            out = previous.reshape(a.shape) + a * self.rate * dt / rudder_max
        return np.minimum(np.maximum(out, -1.0), 1.0).astype(np.float32)


def scenario_constants(env: gym.Env) -> tuple[float, float]:
    """``(dt, rudder_max)`` of the (unwrapped) env's scenario: constants, not model quantities."""
    base = env.unwrapped
    return float(base.dt), float(base.scenario.rudder_max)


class LearnerAction(gym.Wrapper):
    """Training wrapper: the learner acts through an :class:`ActionMap` on the standard env.

    Usable from RL Zoo configs: ``env_wrapper: [{agents.action_map.LearnerAction: {power: 3}}]``.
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
