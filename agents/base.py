"""The one agent interface every controller and learned policy implements, single or batched.

An agent is built for an env (``Agent(env, **params)``), ``reset()`` starts an episode and
``act(observation, info)`` returns an action in the env's action space. Scripted, model-based
agents read the model quantities from ``info`` (the keys ``ShipCourseEnv`` documents); learned
agents read only the observation.

Batching: built for a :class:`~ship_course_env.vector_env.ShipCourseVectorEnv` of ``n`` ships, an
agent acts on the whole batch, ``act(observation (n, 8), info dict of (n,) arrays) -> (n, 1)``;
built for a single env it keeps ``act(observation (8,), info) -> (1,)``. ``reset()`` resets every
ship. Both run the same equations: the scripted laws are compiled functions over the batch axis
(:class:`LawAgent`), and a single env is a batch of one.
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from collections.abc import Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from ship_course_env import numbers
from ship_course_env.contracts import INFO_COLUMN, INFO_CONTRACT_KEYS, N_INFO


class ScenarioNotSupported(ValueError):
    """The agent's law does not apply to this scenario's plant (not a bad parameter): the
    benchmark skips it there, the pins record it as skipped."""


def is_batched(env: Any) -> bool:
    """True for a vector env (the agent then acts on ``(n, 8)`` observations)."""
    return isinstance(getattr(env, "unwrapped", env), gym.vector.VectorEnv)


class Agent(ABC):
    """Base class: ``reset()`` then ``act(observation, info)`` once per env step."""

    #: Registry name (set by subclasses; ``make_agent`` sets the instance's ``spec``).
    name: str = ""
    #: True when the agent reads model quantities from ``info`` (not only the observation).
    uses_model: bool = False
    #: True for a trained policy (the benchmark's verdict tells learned rows from scripted ones).
    learned: bool = False
    #: False: the benchmark runs the agent on the main sweep only, not on the robustness map's
    #: cells (a law too slow for every cell; the run's ``meta.map_excluded`` lists it).
    robustness_map: bool = True
    #: True when ``act`` handles a vector env's batch (``(n, 8)`` in, ``(n, 1)`` out). Agents
    #: without it still run everywhere: the benchmark gives them single envs.
    supports_batch: bool = False

    def __init__(self, env: gym.Env | gym.vector.VectorEnv) -> None:
        base = env.unwrapped
        self.batched = is_batched(env)
        #: Ships the agent acts on (1 for a single env).
        self.num_envs = int(base.num_envs) if self.batched else 1
        self.action_space = base.single_action_space if self.batched else env.action_space
        self.spec = self.name
        self._stats: dict[str, Any] = {}
        # Rudder-angle agents also drive the env's rate mode: they command the rate that brings
        # the rudder to the wanted angle by the end of the interval.
        scenario = getattr(base, "scenario", None)
        self.dt = float(getattr(base, "dt", 0.0) or 0.0)
        self._rate_mode = getattr(scenario, "action_mode", "angle") == "rate"
        self._rate_per_action = 1.0
        if self._rate_mode:
            self._rate_per_action = float(base.dt) * min(
                scenario.rate_action_scale, scenario.rudder_rate_max
            )

    @property
    def stats(self) -> dict[str, Any]:
        """Counters of the current episode (floats; ``(n,)`` arrays for a batched agent)."""
        return self._stats

    @stats.setter
    def stats(self, value: dict[str, Any]) -> None:
        self._stats = value

    def rudder_to_action(self, mu: float, info: Mapping[str, Any]) -> float:
        """The (unclipped) action that commands rudder angle ``mu`` (rad) in the env's mode.

        Angle mode: ``mu / rudder_max``. Rate mode: ``(mu - rudder) / (dt * rate scale)``, the rate
        that reaches ``mu`` at the end of the control interval.
        """
        if self._rate_mode:
            return (mu - info["rudder"]) / self._rate_per_action
        return mu / info["rudder_max"]

    def reset(self) -> None:
        """Start a new episode on every ship (clear internal state and stats)."""
        self.stats = {}

    @abstractmethod
    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """Return the action for this step: ``(1,)``, or ``(n, 1)`` for a batched agent."""

    def _shape(self, actions: np.ndarray) -> np.ndarray:
        """``(n,)`` float actions as the env wants them: ``(n, 1)`` batched, ``(1,)`` single."""
        return actions.reshape(-1, 1) if self.batched else actions.reshape(1)


# ---- info as a matrix -------------------------------------------------------------------------
#: Column of each float ``info`` key in the step kernel's info matrix (``ShipBatch.info``).


#: The ``info`` keys the compiled laws read: the contract's model and reference quantities (the
#: other columns of their matrix stay zero).
LAW_KEYS = tuple(k for k in INFO_CONTRACT_KEYS if k not in ("t", "error"))


_LAW_COLUMNS = np.array([INFO_COLUMN[key] for key in LAW_KEYS])


def info_matrix(info: Mapping[str, Any], n: int) -> np.ndarray:
    """The ``(n, N_INFO)`` float matrix of ``info`` (a single env's dict or a vector env's):
    the columns of ``LAW_KEYS`` filled, a missing one a ``KeyError`` naming it."""
    out = np.zeros((n, N_INFO))
    values = [info[key] for key in LAW_KEYS]
    try:
        # One assignment (a scripted agent's act calls this every step): floats give a
        # (keys,) row, a vector env's (n,) arrays a (keys, n) block.
        out[:, _LAW_COLUMNS] = np.array(values, dtype=np.float64).T
    except ValueError:  # scalars mixed with arrays: broadcast column by column
        for key, value in zip(LAW_KEYS, values, strict=True):
            out[:, INFO_COLUMN[key]] = value
    return out


def as_observations(observation: Any, n: int) -> np.ndarray:
    """Observations as a ``(n, 8)`` float64 matrix (the laws that read them do it in float64)."""
    obs = np.asarray(observation, dtype=np.float64)
    return obs.reshape(n, -1)


class LawAgent(Agent):
    """An agent whose control law is a compiled function over the batch axis.

    Subclasses set ``law_id`` (see :mod:`agents.laws`), ``STAT_KEYS`` and ``STATE_SIZE`` and fill
    ``self.params`` (a float vector). ``act`` turns ``info`` into the kernel's info matrix and
    calls :func:`agents.laws.act_batch`; the benchmark's compiled rollout calls the same law on
    the env's own info matrix, so both paths compute the same numbers.
    """

    supports_batch = True
    law_id: int = -1
    STAT_KEYS: tuple[str, ...] = ()
    STATE_SIZE: int = 1

    def __init__(self, env: gym.Env | gym.vector.VectorEnv) -> None:
        super().__init__(env)
        self.params = np.zeros(0)
        self.state = np.zeros((self.num_envs, self.STATE_SIZE))
        self.counters = np.zeros((self.num_envs, max(1, len(self.STAT_KEYS))))
        self._out = np.zeros(self.num_envs)
        self._every_ship = np.ones(self.num_envs, dtype=np.bool_)

    def reset(self) -> None:
        """Law state back to zero (``mu(0) = 0``, zero integral) on every ship; stats cleared."""
        self.state[:] = 0.0
        self.counters[:] = 0.0

    @property
    def stats(self) -> dict[str, Any]:
        """Counters per episode: floats for a single env, ``(n,)`` arrays for a batch."""
        if self.batched:
            return {k: self.counters[:, j].copy() for j, k in enumerate(self.STAT_KEYS)}
        return {k: float(self.counters[0, j]) for j, k in enumerate(self.STAT_KEYS)}

    @stats.setter
    def stats(self, value: dict[str, Any]) -> None:  # the base class's reset clears it
        self.counters[:] = 0.0

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        from .laws import act_batch

        n = self.num_envs
        act_batch(
            self.law_id,
            info_matrix(info, n),
            as_observations(observation, n),
            self.params,
            self.state,
            self.counters,
            self._every_ship,
            self._out,
            self.dt,
            self._rate_mode,
            self._rate_per_action,
        )
        return self._shape(self._out.astype(np.float32))

    def run_compiled(
        self,
        batch: Any,
        k0: int,
        k_end: int,
        active: np.ndarray,
        length: np.ndarray,
        end: np.ndarray,
        ships: np.ndarray,
        min_active: int,
        rec: np.ndarray,
        rec_cols: np.ndarray,
        filter_params: np.ndarray | None = None,
        filter_counters: np.ndarray | None = None,
    ) -> int:
        """Steps ``k0 .. k_end - 1`` of ``batch`` (the agent's vector env's) in compiled code.

        The batched rollout's fast path (:func:`agents.law_rollout.run_law`): the law, the env's step
        kernel and the record in one loop; returns the next step index. ``filter_params`` and
        ``filter_counters``: the safety filter's (:mod:`agents.safety`) around the law.
        """
        from .law_rollout import run_law

        if filter_params is None or filter_counters is None:
            filter_params, filter_counters = np.zeros(0), np.zeros((0, 4))

        args = batch.step_arguments()
        return run_law(
            self.law_id,
            self.params,
            self.state,
            self.counters,
            self.dt,
            self._rate_mode,
            self._rate_per_action,
            k0,
            k_end,
            active,
            length,
            end,
            ships,
            min_active,
            self._out,
            rec,
            rec_cols,
            filter_params,
            filter_counters,
            args.iparams,
            args.noise_next,
            args.crashed,
            args.obs,
            args.info,
            args.state,
            args.t,
            args.steps,
            batch.n_steps,
            *args.after_clock(),
        )

    def take_rows(self, rows: np.ndarray) -> None:
        """Keep the law state of ``rows`` only (the rollout dropped the other ships)."""
        self.state = self.state[rows].copy()
        self.counters = self.counters[rows].copy()
        self._out = self._out[rows].copy()
        self.num_envs = len(rows)


def state_property(column: int, doc: str) -> property:
    """A law state column as an attribute: a float for a single env, an ``(n,)`` view batched."""

    def get(self: LawAgent) -> Any:
        return self.state[:, column] if self.batched else float(self.state[0, column])

    def put(self: LawAgent, value: Any) -> None:
        self.state[:, column] = value

    return property(get, put, doc=doc)


def check_number(name: str, value: Any, low: float, high: float, low_open: bool = True) -> float:
    """``value`` as a float inside ``(low, high]`` (``[low, high]`` with ``low_open=False``):
    :func:`ship_course_env.numbers.check_number`, the agents' default open at ``low``."""
    return float(numbers.check_number(name, value, low, high, low_open=low_open))
