"""A plain learner's observation with memory: the current observation and its recent rates.

With ``depth = k`` the policy reads ``k`` blocks of the env's ``w`` observation entries: block 0
is the current observation, block ``j >= 1`` is ``(o[t-j+1] - o[t-j]) / dt``, the per-second rate
of every entry over the ``j``-th last control interval. This is the information of a ``k``-frame
stack (the last ``k`` observations, actions included through the observation's rudder and
last-action entries), written so that a network reads the small changes between frames (a
yaw-acceleration response to the last action, the reference's phase advance) at order one
instead of as differences of nearly equal inputs. A ship's first observation of an episode has
no history: its rates are zero (the frame is repeated, not preceded by made-up zeros).

Training (``observation_history`` in a config block: :class:`shipcourse.training.env.VecObservationHistory`)
and the loaded agent (:class:`agents.learned.LearnedAgent`) build it with this class, so the two
see the same numbers.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: Most frames a policy's observation may span (a 40-ms memory at the paper case's 1 ms step).
MAX_DEPTH = 40


def check_depth(depth: Any, where: str = "observation_history") -> int:
    """``depth`` as an int in [1, MAX_DEPTH]; ``ValueError`` naming ``where`` otherwise."""
    if (
        isinstance(depth, bool)
        or not isinstance(depth, (int, np.integer))
        or not (1 <= int(depth) <= MAX_DEPTH)
    ):
        raise ValueError(f"{where}={depth!r}: must be an integer in [1, {MAX_DEPTH}]")
    return int(depth)


class ObservationHistory:
    """The history observations of ``n`` ships (``(n, depth * width)`` float32 rows)."""

    def __init__(self, n: int, depth: int, width: int, dt: float) -> None:
        self.depth, self.width, self.dt = check_depth(depth), int(width), float(dt)
        self.frames = np.zeros((n, self.depth, self.width), dtype=np.float64)
        self.fresh = np.ones(n, dtype=np.bool_)

    def restart(self, rows: Any = slice(None)) -> None:
        """Mark ships whose next observation starts a new episode."""
        self.fresh[rows] = True

    def push(self, obs: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Add the observations ``obs`` (``(n, width)``) of ``rows`` (default: every ship);
        returns the history observations of all ships."""
        obs = np.asarray(obs, dtype=np.float64).reshape(len(self.frames), self.width)
        idx = np.arange(len(self.frames)) if rows is None else np.asarray(rows)
        old = idx[~self.fresh[idx]]
        self.frames[old, 1:] = self.frames[old, :-1]
        self.frames[old, 0] = obs[old]
        new = idx[self.fresh[idx]]
        self.frames[new] = obs[new][:, None, :]
        self.fresh[idx] = False
        return self.current()

    def current(self) -> np.ndarray:
        """The history observations as they stand (a new array)."""
        return self.of(self.frames)

    def of(self, frames: np.ndarray) -> np.ndarray:
        """The history observations of explicit ``frames`` (``(n, depth, width)``, newest
        first), e.g. a terminal observation's, from a ship's frames before its reset."""
        rates = (frames[:, :-1] - frames[:, 1:]) / self.dt
        flat = np.concatenate([frames[:, :1], rates], axis=1).reshape(len(frames), -1)
        return flat.astype(np.float32)

    def bounds(self, bound: float) -> np.ndarray:
        """Per-entry bounds of the history observation for observation entries in
        ``[-bound, bound]``: ``bound`` for the current block, ``2 bound / dt`` for the rates."""
        rate = 2.0 * bound / self.dt
        return np.repeat([bound] + [rate] * (self.depth - 1), self.width).astype(np.float32)
