"""Residual learners: a policy that corrects the ZD law (8) instead of replacing it.

``ppo-residual`` and ``sac-residual`` command the yaw acceleration of the ZD law plus a learned
correction, recomputed every control interval::

    mu = (b(gamma) + s sign(a) |a|^p) / phi0          (b of eq. 12 at the base gain gamma)

``a`` in [-1, 1] is the policy's output, decided every ``hold`` intervals and held in between;
``s`` (rad/s^2) is its authority. ``error_limit > 0`` clips the heading error in ``b``'s
``gamma^2`` term to ``+-error_limit`` (it bounds the yaw-rate transient of a large initial error;
within the limit ``b`` is ZD's). With ``a = 0`` the command is exactly the base law's (ZD's
without a limit). ``ppo-gain`` is the
interpretable variant: its action picks the base law's gain for the next ``hold`` intervals,
``gamma = gamma_min (gamma_max / gamma_min)^((a + 1) / 2)``, and the command is ZD's at that gain.

``ppo-robust`` is the residual design trained for the cells where the base
crashes (command delay, +-50 % model errors, sensor noise): no action cost, a large authority, a
decision every few control intervals, and a frame stack (``stack`` > 1: the policy sees the
features of its last ``stack`` decisions, newest first, so it can read the lag between its
commands and the response). On the Mariner its law is a gain schedule (kind ``gain`` over the
ship's ``zd`` row); the law's kind is the policy's, recorded in its metadata.

``ppo-delay`` is the residual over the predictor (``predict_steps`` > 0,
:mod:`agents.predictor`): the law, its features and its base read the info rows predicted across
the command delay the predictor identifies, in the agent and in the training env alike; its base
row is ``predictor:gamma=G,...``.

The policy sees the env's observation (8 entries) and six features of the law, each on a
symmetric log scale ``sign(x) log(1 + |x| / x0) / log(1 + 1e4)`` so that errors from 1e-5 to
1 rad are all visible to the network: the heading error, its rate, its time integral, ``b``, the
drift ``N(x2)`` of the nominal model and the last action. The residual learners use the model
(``phi0, phi1, phi2`` from ``info``, as ZD does): ``uses_model = True``.

One definition: :class:`ResidualLaw` (its compiled :meth:`~ResidualLaw.commands` and
:meth:`~ResidualLaw.features`) is what the training env (``shipcourse.training.residual``) and
:class:`ResidualAgent` call, and the policy's metadata records the law's parameters.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import Any

import gymnasium as gym
import numba
import numpy as np

from ship_course_env.contracts import INFO_COLUMN, OBS_BOUND, OBS_SIZE
from ship_course_env.scenarios import scenario_family

from .base import Agent, info_matrix

from .laws import drift, floored, limited_yaw, zd_b  # isort: skip  (drops a stale cache first)

from ship_course_env.kernels import needs_refill, record_step, step_kernel

#: Learner name -> (algorithm, law kind).
LEARNERS = {
    "ppo-residual": ("ppo", "residual"),
    "sac-residual": ("sac", "residual"),
    "ppo-gain": ("ppo", "gain"),
    "ppo-robust": ("ppo", "residual"),
    "ppo-delay": ("ppo", "residual"),
    "ppo-tuned": ("ppo", "gain"),
}
#: Config block prefix of a learner whose block is not named after its law kind.
BLOCK_PREFIX = {"ppo-robust": "robust", "ppo-delay": "delay", "ppo-tuned": "tuned"}
KINDS = ("residual", "gain")
N_FEATURES = 6
#: Observation size of a residual policy: the env's observation and the law's features.
POLICY_OBS_SIZE = OBS_SIZE + N_FEATURES
_LOG_SPAN = math.log1p(1e4)
_K = INFO_COLUMN
_YAW, _RATE, _REF, _REF1, _REF2 = (
    _K["yaw"],
    _K["yaw_rate"],
    _K["yaw_ref"],
    _K["yaw_ref_dot"],
    _K["yaw_ref_ddot"],
)
_PHI0, _PHI1, _PHI2, _RUDDER_MAX = _K["phi0"], _K["phi1"], _K["phi2"], _K["rudder_max"]


@numba.njit(cache=True)
def _gain(kind: int, a: float, gamma: float, gamma_min: float, gamma_max: float) -> float:
    if kind == 1:
        u = 0.5 * (min(max(a, -1.0), 1.0) + 1.0)
        return gamma_min * (gamma_max / gamma_min) ** u
    return gamma


@numba.njit(cache=True)
def _base_b(row: np.ndarray, gamma: float, error_limit: float) -> float:
    # ZD's b (eq. 12) with the heading error clipped to +-error_limit (0: no limit): the very
    # expression the scripted ``zd`` law computes with its ``error_limit`` (agents.laws).
    x1 = limited_yaw(row[_YAW], row[_REF], error_limit)
    return zd_b(
        x1, row[_RATE], row[_PHI0], row[_PHI1], row[_PHI2], row[_REF], row[_REF1], row[_REF2], gamma
    )


@numba.njit(cache=True)
def _commands(
    kind, gamma, gamma_min, gamma_max, authority, power, phi0_floor, error_limit, action, info, out
):
    # The rudder action (fraction of rudder_max, clipped to [-1, 1]) of every ship.
    for i in range(info.shape[0]):
        row = info[i]
        a = min(max(action[i], -1.0), 1.0)
        g = _gain(kind, a, gamma, gamma_min, gamma_max)
        b = _base_b(row, g, error_limit)
        if kind == 0:
            b += authority * math.copysign(abs(a) ** power, a)
        frac = b / floored(row[_PHI0], phi0_floor) / row[_RUDDER_MAX]
        if not math.isfinite(frac):  # only for a non-finite model quantity: no command
            frac = 0.0
        out[i] = min(max(frac, -1.0), 1.0)


@numba.njit(cache=True, inline="always")
def _symlog(x: float, scale: float) -> float:
    v = math.copysign(math.log1p(abs(x) / scale), x) / _LOG_SPAN
    return v if math.isfinite(v) else 0.0


@numba.njit(cache=True)
def _features(gamma, authority, error_scale, error_limit, obs, info, integral, last, out):
    for i in range(info.shape[0]):
        row = info[i]
        for k in range(OBS_SIZE):
            out[i, k] = obs[i, k]
        x2 = row[_RATE]
        b = _base_b(row, gamma, error_limit)
        n = drift(x2, row[_PHI0], row[_PHI1], row[_PHI2])
        accel_scale = 1e-3 * authority
        out[i, OBS_SIZE] = _symlog(row[_YAW] - row[_REF], error_scale)
        out[i, OBS_SIZE + 1] = _symlog(x2 - row[_REF1], error_scale * max(gamma, 1.0))
        out[i, OBS_SIZE + 2] = _symlog(integral[i], error_scale)
        out[i, OBS_SIZE + 3] = _symlog(b, accel_scale)
        out[i, OBS_SIZE + 4] = _symlog(n, accel_scale)
        out[i, OBS_SIZE + 5] = min(max(last[i], -1.0), 1.0)
        for k in range(POLICY_OBS_SIZE):
            out[i, k] = min(max(out[i, k], -OBS_BOUND), OBS_BOUND)


@numba.njit(cache=True)
def _integrate(integral, info, dt):
    # The heading error's time integral (measured error, one term per control interval).
    for i in range(info.shape[0]):
        v = integral[i] + (info[i, _YAW] - info[i, _REF]) * dt
        integral[i] = min(max(v, -OBS_BOUND), OBS_BOUND) if math.isfinite(v) else 0.0


#: ZD's default ``phi0_floor`` (agents.zeroing.ZDAgent): left out of a base spec.
ZD_PHI0_FLOOR = 1e-6


def _number(x: float) -> str:
    # The shortest text that parses back to the same float ("250", "0.2", "0.004").
    text = repr(float(x))
    return text[:-2] if text.endswith(".0") else text


@numba.njit(cache=True)
def _run_held(
    law, held, integral, dt, integrate_first, k0, k_end, active, length, end, ships, out, action,
    rec, rec_cols, iparams, noise_next, crashed, info, b_state, b_t, b_steps, b_n_steps,
    *step_args
):  # fmt: skip
    # Steps k0 .. k_end - 1 of a batch with the policy's decisions ``held``: per step the error
    # integral (not before the first command of a decision: the caller added it before the
    # features), the law's command rounded to the float32 action, the env's step kernel and the
    # record (as agents.law_rollout.run_law, which documents the arguments). Returns where it
    # stopped: k_end, the step after every ship ended, or the step at which a ship's noise chunk
    # needs a refill.
    kind, gamma, gamma_min, gamma_max, authority, power, phi0_floor, error_limit = law
    for k in range(k0, k_end):
        if needs_refill(active, iparams, noise_next):
            return k
        if k > k0 or integrate_first:
            _integrate(integral, info, dt)
        _commands(kind, gamma, gamma_min, gamma_max, authority, power, phi0_floor, error_limit,
                  held, info, out)  # fmt: skip
        for i in range(out.shape[0]):
            action[i] = float(np.float32(out[i]))
        step_kernel(action, active, b_state, b_t, b_steps, *step_args)
        alive = record_step(
            k, active, info, crashed, b_steps, b_n_steps, rec, rec_cols, length, end, ships
        )
        if alive < 1:
            return k + 1
    return k_end


def _check(name: str, value: Any, low: float, high: float) -> float:
    ok = isinstance(value, (int, float, np.integer, np.floating)) and not isinstance(value, bool)
    v = float(value) if ok else math.nan
    if not (math.isfinite(v) and low < v <= high):
        raise ValueError(f"residual law {name}={value!r}: allowed range is ({low}, {high}]")
    return v


@dataclass(frozen=True)
class ResidualLaw:
    """The base law, its correction and the policy's features (see the module docstring)."""

    kind: str = "residual"
    gamma: float = 50.0  # base gain (rad/s) of b (eq. 12); the features' gain for kind "gain"
    authority: float = 50.0  # s (rad/s^2): the largest yaw-acceleration correction
    power: float = 1.0  # p: the correction is s sign(a) |a|^p
    hold: int = 10  # control intervals per decision
    gamma_min: float = 5.0  # kind "gain": the gain range
    gamma_max: float = 100.0
    error_scale: float = 1e-4  # x0 of the error features (rad): the reward's resolution
    phi0_floor: float = 1e-6  # ZD's degenerate-denominator rule
    # > 0: the base law's heading error (its gamma^2 term) clipped to +-this (rad); 0: plain ZD
    error_limit: float = 0.0
    stack: int = 1  # decisions whose features the policy sees (newest first)
    # > 0: the base is ZD at the state predicted across the command delay, identified up to this
    # many control intervals (agents.predictor, the ``predictor`` row); 0: ZD at the measurement
    predict_steps: int = 0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise ValueError(f"residual law kind={self.kind!r}: must be one of {KINDS}")
        for name, low, high in (
            ("gamma", 0.0, 1e4),
            ("authority", 0.0, 1e8),
            ("power", 0.0, 10.0),
            ("gamma_min", 0.0, 1e4),
            ("gamma_max", 0.0, 1e4),
            ("error_scale", 0.0, 1e3),
            ("phi0_floor", 0.0, 1e3),
        ):
            _check(name, getattr(self, name), low, high)
        if self.error_limit != 0.0:
            _check("error_limit", self.error_limit, 0.0, 10.0)
        if self.power < 1.0:
            raise ValueError(f"residual law power={self.power!r}: allowed range is [1, 10]")
        if self.gamma_min > self.gamma_max:
            raise ValueError(
                f"residual law gamma_min={self.gamma_min!r} > gamma_max={self.gamma_max!r}"
            )
        h = self.hold
        if isinstance(h, bool) or not isinstance(h, (int, np.integer)) or not 1 <= h <= 10_000:
            raise ValueError(f"residual law hold={h!r}: must be an integer in [1, 10000]")
        k = self.stack
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 1 <= k <= 64:
            raise ValueError(f"residual law stack={k!r}: must be an integer in [1, 64]")
        k = self.predict_steps
        if isinstance(k, bool) or not isinstance(k, (int, np.integer)) or not 0 <= k <= 1000:
            raise ValueError(f"residual law predict_steps={k!r}: must be an integer in [0, 1000]")

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> ResidualLaw:
        """The law recorded in a policy's metadata (unknown keys are an error)."""
        names = {f.name for f in fields(cls)}
        unknown = set(data) - names
        if unknown:
            raise ValueError(f"residual law: unknown field(s) {sorted(unknown)}; allowed {names}")
        return cls(**dict(data))

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @property
    def kind_id(self) -> int:
        return KINDS.index(self.kind)

    @property
    def base_gamma(self) -> float:
        """The gain of the base law: ``gamma``, or for kind ``gain`` the gain of action 0
        (the geometric mean of the range), computed by the compiled law itself."""
        return float(_gain(self.kind_id, 0.0, self.gamma, self.gamma_min, self.gamma_max))

    @property
    def base_spec(self) -> str:
        """The scripted agent spec of the base law (the policy's action held at 0):
        ``zd:gamma=G`` plus ``error_limit`` and ``phi0_floor`` where they are not ZD's defaults;
        with ``predict_steps`` ``predictor:gamma=G,max_steps=N`` (:mod:`agents.predictor`).
        Its episodes are those of :class:`ResidualBaseAgent` (tests/test_residual.py)."""
        params: dict[str, float] = {"gamma": self.base_gamma}
        if self.error_limit > 0.0:
            params["error_limit"] = self.error_limit
        if self.phi0_floor != ZD_PHI0_FLOOR:
            params["phi0_floor"] = self.phi0_floor
        if self.predict_steps > 0:
            params["max_steps"] = self.predict_steps
            return "predictor:" + ",".join(f"{k}={_number(v)}" for k, v in params.items())
        return "zd:" + ",".join(f"{k}={_number(v)}" for k, v in params.items())

    def make_predictor(self, n: int, dt: float) -> Any:
        """The :class:`agents.predictor.DelayPredictor` of ``n`` ships the law reads its rows
        through, or ``None`` (``predict_steps = 0``: the measured rows)."""
        if self.predict_steps == 0:
            return None
        from .predictor import DelayPredictor

        return DelayPredictor(n, dt, self.predict_steps)

    @property
    def obs_size(self) -> int:
        """The policy's observation size: ``stack`` frames of the law's features."""
        return POLICY_OBS_SIZE * self.stack

    def commands(self, action: np.ndarray, info: np.ndarray, out: np.ndarray) -> np.ndarray:
        """Rudder actions ``(n,)`` in [-1, 1] for decisions ``action (n,)`` and the info matrix
        ``(n, N_INFO)`` (columns of ``INFO_FLOAT_KEYS``); written into ``out``."""
        _commands(
            self.kind_id,
            self.gamma,
            self.gamma_min,
            self.gamma_max,
            self.authority,
            self.power,
            self.phi0_floor,
            self.error_limit,
            np.ascontiguousarray(action, dtype=np.float64).reshape(-1),
            info,
            out,
        )
        return out

    def features(
        self,
        obs: np.ndarray,
        info: np.ndarray,
        integral: np.ndarray,
        last: np.ndarray,
        out: np.ndarray,
    ) -> np.ndarray:
        """The policy's observation ``(n, POLICY_OBS_SIZE)`` (float32 ``out``)."""
        _features(
            self.gamma,
            self.authority,
            self.error_scale,
            self.error_limit,
            np.ascontiguousarray(obs, dtype=np.float64),
            info,
            integral,
            last,
            out,
        )
        return out

    def integrate(self, integral: np.ndarray, info: np.ndarray, dt: float) -> None:
        """Add one interval's error to the integral feature (after each env step)."""
        _integrate(integral, info, dt)

    def compiled_args(self) -> tuple[Any, ...]:
        """The law's parameters as :func:`_run_held` takes them."""
        return (self.kind_id, self.gamma, self.gamma_min, self.gamma_max, self.authority,
                self.power, self.phi0_floor, self.error_limit)  # fmt: skip


class FrameStack:
    """The last ``depth`` feature frames of every ship, newest first, as one flat row.

    A ship's first frame after :meth:`restart` fills every slot (no made-up history of zeros).
    """

    def __init__(self, n: int, depth: int, width: int = POLICY_OBS_SIZE) -> None:
        self.width = width
        self.frames = np.zeros((n, depth * width), dtype=np.float32)
        self.fresh = np.ones(n, dtype=np.bool_)

    def restart(self, rows: Any = slice(None)) -> None:
        """Mark ships whose next frame starts a new episode."""
        self.fresh[rows] = True

    def push(self, features: np.ndarray, rows: np.ndarray | None = None) -> np.ndarray:
        """Add a frame for ``rows`` (default: every ship); returns a copy of the stacks."""
        w, depth = self.width, self.frames.shape[1] // self.width
        idx = np.arange(len(self.frames)) if rows is None else np.asarray(rows)
        old = idx[~self.fresh[idx]]
        self.frames[old, w:] = self.frames[old, :-w]
        self.frames[old, :w] = features[old]
        new = idx[self.fresh[idx]]
        self.frames[new] = np.tile(features[new], (1, depth))
        self.fresh[idx] = False
        return self.frames.copy()


def shipped_residual_policies(directory: str | Path | None = None) -> dict[str, list[str]]:
    """Learner -> scenarios with a shipped ``LEARNER-SCENARIO`` policy (``-`` in the learner
    name written ``_``) in ``directory`` (default: the shipped models)."""
    from .learned import MODELS_DIR

    folder = Path(directory) if directory is not None else MODELS_DIR
    out: dict[str, list[str]] = {}
    for learner in LEARNERS:
        for meta in sorted(folder.glob(f"{learner.replace('-', '_')}-*.json")):
            if meta.with_suffix(".zip").exists():
                out.setdefault(learner, []).append(meta.stem.partition("-")[2])
    return out


def policy_base_spec(learner: str, scenario: str, path: str | Path | None = None) -> str:
    """The base spec of ``learner``'s policy for ``scenario`` (``NAME-random`` uses ``NAME``'s),
    or of the policy file ``path``, read from its metadata alone (no torch): what the benchmark
    plans the base row with. ``ValueError`` / ``FileNotFoundError`` when there is no such policy."""
    from .learned import MODELS_DIR
    from .policy_file import policy_files, read_metadata

    if path is None:
        family = scenario_family(scenario)
        path = MODELS_DIR / f"{learner.replace('-', '_')}-{family}.zip"
    _, meta_path = policy_files(path)
    if not meta_path.exists():
        raise FileNotFoundError(f"no policy metadata {meta_path}")
    try:
        law = ResidualLaw.from_dict(read_metadata(meta_path)["residual_law"])
    except (KeyError, TypeError) as exc:
        raise ValueError(f"{meta_path}: metadata has no valid residual_law: {exc}") from None
    return law.base_spec


def _actor(model: Any) -> Any:
    """The array actor of an SB3 model or of a loaded torch policy (one forward per batch)."""
    from types import SimpleNamespace

    from .actor import actor_from_sb3

    return actor_from_sb3(model if hasattr(model, "policy") else SimpleNamespace(policy=model))


class ResidualAgent(Agent):
    """A trained residual (or gain-scheduling) policy over ZD, acting on single or batched envs.

    ``make_agent("ppo-residual", env)`` loads ``models/ppo_residual-SCENARIO.*``; ``path=...``
    loads another policy file. The agent keeps the decision, the error integral and the last
    action per ship, and calls the same :class:`ResidualLaw` as training.
    """

    uses_model = True
    learned = True
    supports_batch = True
    learner = ""

    def __init__(
        self, env: gym.Env, path: str | Path | None = None, allow_off_scenario: bool = False
    ) -> None:
        from .learned import load_policy, policy_path
        from .policy_file import parse_flag

        super().__init__(env)
        if self._rate_mode:
            raise ValueError(
                f"{self.learner}: the residual law commands rudder angles; "
                "the env has action_mode='rate' (use action_mode='angle')"
            )
        algo, _ = LEARNERS[self.learner]
        stem = self.learner.replace("-", "_")
        self.path = Path(path) if path is not None else policy_path(stem, env)
        self.model, self.obs_rms, _, self.metadata = load_policy(self.path, algo)
        if self.metadata.get("learner") != self.learner:
            raise ValueError(
                f"{self.path} holds a {self.metadata.get('learner')!r} policy, not {self.learner!r}"
            )
        try:
            self.law = ResidualLaw.from_dict(self.metadata["residual_law"])
        except (KeyError, TypeError) as exc:
            raise ValueError(f"{self.path}: metadata has no valid residual_law: {exc}") from None
        family = scenario_family(env.unwrapped.scenario.name)
        trained = self.metadata.get("scenario")
        if trained != family and not parse_flag(allow_off_scenario, "allow_off_scenario"):
            raise ValueError(
                f"policy {self.path} was trained for scenario {trained!r}, the env runs "
                f"{family!r}; pass allow_off_scenario=true to run it there on purpose"
            )
        shape = tuple(self.model.observation_space.shape)
        if shape != (self.law.obs_size,):
            raise ValueError(
                f"{self.path}: policy observation shape {shape}, expected ({self.law.obs_size},)"
            )
        self.actor = _actor(self.model)
        n = self.num_envs
        self._feat = np.zeros((n, POLICY_OBS_SIZE), dtype=np.float32)
        self._out = np.zeros(n)
        self._action = np.zeros(n)
        self.reset()

    @classmethod
    def from_model(cls, env: gym.Env, model: Any, law: ResidualLaw) -> ResidualAgent:
        """An agent around a policy in memory (training's held-out evaluation)."""
        agent = cls.__new__(cls)
        Agent.__init__(agent, env)
        agent.path, agent.metadata, agent.model, agent.obs_rms = None, {}, model, None
        agent.law = law
        agent.actor = _actor(model)
        n = agent.num_envs
        agent._feat = np.zeros((n, POLICY_OBS_SIZE), dtype=np.float32)
        agent._out = np.zeros(n)
        agent._action = np.zeros(n)
        agent.reset()
        return agent

    @property
    def base_spec(self) -> str:
        """The scripted spec of this policy's base law (:attr:`ResidualLaw.base_spec`)."""
        return self.law.base_spec

    def reset(self) -> None:
        """New episode on every ship: no decision yet, zero integral and last action."""
        super().reset()
        n = self.num_envs
        self._steps = 0
        self._integral = np.zeros(n)
        self._last = np.zeros(n)
        self._held = np.zeros(n)
        self._stack = FrameStack(n, self.law.stack)
        self._predictor = self.law.make_predictor(n, self.dt)

    def decide(self, features: np.ndarray) -> np.ndarray:
        """The deterministic policy decisions ``(n,)`` in [-1, 1] for the stacked features
        ``(n, law.obs_size)``."""
        x = features
        if self.obs_rms is not None:
            from .learned import normalize_obs

            x = normalize_obs(features, self.obs_rms)
        return np.clip(np.asarray(self.actor(x), dtype=np.float64).reshape(-1), -1.0, 1.0)

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """The rudder action: the law's command for the held decision (a new one every
        ``hold`` steps). ``(1,)`` for a single env, ``(n, 1)`` batched."""
        n = self.num_envs
        rows = info_matrix(info, n)
        if self._steps > 0:
            self.law.integrate(self._integral, rows, self.dt)
        if self._predictor is not None:  # the law reads the rows predicted across the delay
            rows = self._predictor.predict(rows)
        if self._steps % self.law.hold == 0:
            obs = np.asarray(observation, dtype=np.float64).reshape(n, -1)
            self.law.features(obs, rows, self._integral, self._last, self._feat)
            self._held = self.decide(self._stack.push(self._feat))
            self._last = self._held.copy()
        self._steps += 1
        self.law.commands(self._held, rows, self._out)
        actions = self._out.astype(np.float32)
        if self._predictor is not None:
            self._predictor.record(actions)
        return self._shape(actions)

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
    ) -> int:
        """The batched rollout's fast path: the policy decides in Python (one forward pass for
        the batch) and the law, the env's step kernel and the record run the ``hold`` steps of
        the decision in compiled code. The same numbers as :meth:`act` step by step (tested)."""
        if self._predictor is not None:
            raise ValueError(f"{self.learner}: a predictor law steps through act (ppo-delay)")
        info, hold = batch.info, self.law.hold
        resume = self._steps % hold != 0  # mid-decision after a noise refill
        if not resume:
            if self._steps > 0:
                self.law.integrate(self._integral, info, self.dt)
            obs = np.asarray(batch.obs, dtype=np.float64).reshape(self.num_envs, -1)
            self.law.features(obs, info, self._integral, self._last, self._feat)
            self._held = self.decide(self._stack.push(self._feat))
            self._last = self._held.copy()
        stop = min(k_end, k0 + hold - self._steps % hold)
        args = batch.step_arguments()
        k = _run_held(
            self.law.compiled_args(), self._held, self._integral, self.dt, resume, k0, stop,
            active, length, end, ships, self._out, self._action, rec, rec_cols, args.iparams,
            args.noise_next, args.crashed, args.info, args.state, args.t, args.steps,
            batch.n_steps, *args.after_clock(),
        )  # fmt: skip
        self._steps += k - k0
        return k


class ResidualBaseAgent(Agent):
    """The base law of a :class:`ResidualLaw` alone (the policy's action held at 0): what a
    residual policy starts from. Not registered: the registered scripted law
    :attr:`ResidualLaw.base_spec` (``zd:gamma=250,error_limit=0.004``) gives the same episodes
    (benchmarks/learners.py runs this class as ``base:gamma=200,error_limit=0.005``)."""

    name = "base"
    uses_model = True
    supports_batch = True

    def __init__(self, env: gym.Env, law: ResidualLaw) -> None:
        super().__init__(env)
        if self._rate_mode:
            raise ValueError("the residual law commands rudder angles (use action_mode='angle')")
        self.law = law
        self.base_spec = law.base_spec
        self._zero = np.zeros(self.num_envs)
        self._out = np.zeros(self.num_envs)
        self.reset()

    def reset(self) -> None:
        """New episode: no commands in flight (the predictor's history, if the law has one)."""
        super().reset()
        self._predictor = self.law.make_predictor(self.num_envs, self.dt)

    def act(self, observation: np.ndarray, info: Mapping[str, Any]) -> np.ndarray:
        """The base law's rudder action: ``(1,)`` for a single env, ``(n, 1)`` batched."""
        rows = info_matrix(info, self.num_envs)
        if self._predictor is not None:
            rows = self._predictor.predict(rows)
        self.law.commands(self._zero, rows, self._out)
        actions = self._out.astype(np.float32)
        if self._predictor is not None:
            self._predictor.record(actions)
        return self._shape(actions)


class PPOResidualAgent(ResidualAgent):
    """PPO residual on the commanded yaw acceleration over ZD."""

    name = learner = "ppo-residual"


class SACResidualAgent(ResidualAgent):
    """SAC residual on the commanded yaw acceleration over ZD."""

    name = learner = "sac-residual"


class PPOGainAgent(ResidualAgent):
    """PPO gain scheduling: the action picks ZD's gain for the next decision interval."""

    name = learner = "ppo-gain"


class PPORobustAgent(ResidualAgent):
    """PPO over ZD (a residual, or on the Mariner a gain schedule) trained for command delay,
    model error and noise (frame stack)."""

    name = learner = "ppo-robust"


class PPODelayAgent(ResidualAgent):
    """PPO residual over the predictor (ZD at the state predicted across the identified command
    delay, :mod:`agents.predictor`), trained for delays of 0-5 ms with model error and noise.
    Steps through :meth:`act` (the predictor's history is per step)."""

    name = learner = "ppo-delay"
    run_compiled = None  # type: ignore[assignment]  (the batched rollout then calls act)


class PPOTunedAgent(ResidualAgent):
    """PPO gain scheduling over the scenario's tuned ZD row (``zd:gains=tuned``: on the paper
    case gamma 100, no error clip): a = 0 is that row, the action moves the gain on a log scale."""

    name = learner = "ppo-tuned"


RESIDUAL_AGENTS: dict[str, type[ResidualAgent]] = {
    "ppo-residual": PPOResidualAgent,
    "sac-residual": SACResidualAgent,
    "ppo-gain": PPOGainAgent,
    "ppo-robust": PPORobustAgent,
    "ppo-delay": PPODelayAgent,
    "ppo-tuned": PPOTunedAgent,
}
