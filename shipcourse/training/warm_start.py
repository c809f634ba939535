"""Behaviour-cloning warm start of a plain learner from a scripted, observation-only teacher.

A config block's ``warm_start`` entry (train.py, fresh runs only) makes the run start from a
policy fitted to a teacher's actions instead of from a random network; RL then fine-tunes it and
the held-out selection also scores the cloned policy itself (step 0). A warm-started policy is
labelled as such in its metadata (``warm_start``): it is not pure reinforcement learning.

The teacher, :class:`ObservationPD`, is a PD law with drift cancellation that reads only what
the learner reads, the 8 observation entries, and speaks the learner's action (the ``accel``
map's ``a``); so a policy network can represent it exactly, and nothing of ``info`` (the true
phi0, the episode's scales) enters the cloned policy. On ``NAME-random`` the observation's
scales (the episode's reference peaks ``H, R, A`` and max phi0) are unknown to a memoryless
policy: the teacher uses the canonical episode's, and ``rate_scale`` (the yaw-rate scale its
drift estimate assumes) above the canonical ``R`` over-cancels the drift on slow references,
which damps, where under-cancelling it on fast ones lets the cubic drift escape.

With ``tdc > 0`` the teacher is :class:`ObservationTDC` instead, for a policy with an
observation history (``observation_history >= 2``): time-delay control on the last control
interval's measured yaw-acceleration response, its gain estimated from the history too, so the
cloned policy can represent it (it reads nothing the policy does not).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:  # the config check imports this module: keep it light
    from agents.action_map import ActionMap

#: The ``warm_start`` entry's keys and defaults (gains in 1/s^2 and 1/s, ``rate_cap`` in units of
#: the episode's peak reference rate (10, the observation's bound: none), ``horizon`` the
#: collection episodes' length in s (0: the training env's), ``steps`` in decisions per
#: collection env, ``noise`` the std of the executed action's perturbation, ``tdc`` the
#: :class:`ObservationTDC` teacher's gain factor (0: the :class:`ObservationPD` teacher),
#: ``singular`` the fraction of ``n_envs`` added as collection envs at phi0's near-singular
#: corner, :func:`ship_course_env.scenarios.singular_corner`; ``dagger`` rounds in which
#: the clone acts, the teacher labels and the clone is refitted; PPO only; every episode's first
#: ``start_steps`` samples count ``start_weight`` times in the fit).
DEFAULTS: dict[str, float] = {
    "kp": 20000.0,
    "kd": 450.0,
    "rate_scale": 1.0,
    "rate_limit": 0.6,
    "rate_cap": 10.0,
    "horizon": 0.0,
    "steps": 40000,
    "n_envs": 32,
    "noise": 0.05,
    "epochs": 20,
    "batch_size": 4096,
    "learning_rate": 1e-3,
    "value": 1,
    "critic_steps": 5000,
    "tdc": 0.0,
    "singular": 0.0,
    "dagger": 0,
    "start_steps": 100,
    "start_weight": 1,
}
#: The SAC actor's log std after cloning (exp(-3) x the authority: about 20 rad/s^2 of noise).
SAC_LOG_STD = -3.0
LABEL = "behaviour cloning from the observation-only PD teacher, then RL fine-tuning"
TDC_LABEL = (
    "behaviour cloning from the observation-history time-delay-control teacher, then RL fine-tuning"
)


@dataclass(frozen=True)
class ObservationPD:
    """``u = y_d'' - kp e - kd e' - (phi1 x + phi2 x^3)`` on the observation, as an accel action.

    ``e = H obs[0]``, ``e' = R obs[1]``, ``y_d'' = A obs[4]`` with the canonical scales ``H, R,
    A``; ``x = rate_scale (obs[1] + obs[3])`` estimates the yaw rate; the action is
    ``u / authority`` clipped to [-1, 1], ``authority = scale rudder_max max phi0`` being the
    accel map's yaw acceleration at ``a = 1`` on the canonical episode (Fu et al. 2019's plant
    ``x2' = phi0 mu + phi1 x2 + phi2 x2^3``; the law is feedback linearization with a PD outer
    loop, Khalil, *Nonlinear Systems*, Sec. 13.2).
    """

    kp: float
    kd: float
    rate_scale: float
    rate_limit: float
    heading_scale: float
    rate_obs_scale: float
    accel_scale: float
    phi1: float
    phi2: float
    authority: float
    rate_cap: float = np.inf

    @classmethod
    def for_scenario(
        cls,
        scenario: str,
        action_map: ActionMap,
        kp: float,
        kd: float,
        rate_scale: float,
        rate_limit: float = np.inf,
        rate_cap: float = np.inf,
    ) -> ObservationPD:
        """The teacher for ``scenario``'s canonical constants and an ``accel`` action map."""
        from ship_course_env.scenarios import make_scenario, scenario_family

        if action_map.mode != "accel" or action_map.power != 1.0:
            raise ValueError(
                f"warm_start: the teacher acts through the accel map with power 1; the config's "
                f"action map is mode={action_map.mode!r}, power={action_map.power}"
            )
        canonical = make_scenario(scenario_family(scenario))
        h, r, a = canonical.scales()
        schedule, phi1, phi2 = canonical.plant()
        grid = np.linspace(0.0, canonical.horizon, 4001)
        max_phi0 = max(abs(schedule(float(t))[0]) for t in grid)
        authority = action_map.scale * canonical.rudder_max * max_phi0
        return cls(kp, kd, rate_scale, rate_limit, h, r, a, phi1, phi2, authority, rate_cap)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Teacher actions, shape ``(n, 1)``, for observations ``(n, 8)``."""
        obs = np.asarray(obs, dtype=np.float64)
        e, de = self.heading_scale * obs[:, 0], self.rate_obs_scale * obs[:, 1]
        x = self.rate_scale * (obs[:, 1] + obs[:, 3])
        # PD as a rate loop: the error asks for the error rate -kp/kd e, at most rate_limit.
        wanted = np.clip(-self.kp / self.kd * e, -self.rate_limit, self.rate_limit)
        # The target yaw rate in the observation's units (the episode's own peak reference rate
        # R) is capped: rate_limit is in rad/s at the canonical R, and on top of a fast
        # reference it would ask for a rate past the cubic drift's escape.
        target = np.clip(obs[:, 3] + wanted / self.rate_obs_scale, -self.rate_cap, self.rate_cap)
        wanted = (target - obs[:, 3]) * self.rate_obs_scale
        u = (
            self.accel_scale * obs[:, 4]
            - self.kd * (de - wanted)
            - (self.phi1 * x + self.phi2 * x**3)
        )
        return np.clip(u / self.authority, -1.0, 1.0)[:, None]


@dataclass(frozen=True)
class ObservationTDC:
    """Time-delay control (Youcef-Toumi and Ito 1990) on an observation history, as accel actions.

    In the observation's units the error rate ``z = obs[1]`` obeys ``z' = g a + b`` with the
    learner action ``a``, the gain ``g = scale rudder_max max phi0 / R`` and the drift and
    reference terms ``b``. The last interval's rate ``z'`` (history block 1) and the action that
    acted there (the applied rudder ``obs[6]`` in learner units, so a saturated rudder does not
    wind up) give ``b``; the new action is ``a = a_last + (v - z') / g_hat`` (``jerk`` map:
    ``(v - z') / g_hat``, the map adds it to the applied rudder), stable for
    ``0 < g / g_hat < 2``. ``v = -kd (z - w)`` follows the scaled target rate error ``w``: the
    heading loop's ``-kp/kd e`` limited to ``rate_limit`` and the total rate to ``rate_cap`` (as
    in :class:`ObservationPD`).

    ``g_hat = ratio scale rudder_max level (1 + c) / (rh h)`` is read from the history alone, on
    the paper family (phi0 ``= level (sin + c)``, a one-sine reference): the phi0 entry
    ``(sin + c) / (1 + c)`` and its rate give the offset ``c``; the reference entries' phase
    advance gives ``rh = R / H`` (the reference's peak rate over the observation's heading
    scale); ``H`` itself is 1 where the reference's amplitude is below the heading scale
    (``rh`` over the phase rate is then below 1) and ``heading`` (a guess within the amplitude
    range) otherwise; ``level`` is the canonical episode's. A ship's first observation (no
    history: all rates zero) gets action 0.
    """

    kp: float
    kd: float
    rate_limit: float
    rate_cap: float
    ratio: float
    scale: float
    rudder_max: float
    dt: float
    heading_scale: float
    rate_obs_scale: float
    level: float
    heading: float
    offsets: tuple[float, float]
    mode: str = "accel"
    width: int = 8

    @classmethod
    def for_scenario(
        cls, scenario: str, action_map: ActionMap, cfg: dict[str, float], width: int = 8
    ) -> ObservationTDC:
        """The teacher for the paper family's canonical constants and an ``accel`` action map."""
        from ship_course_env.scenarios import make_scenario, scenario_family
        from ship_course_env.schedules import PaperSinusoid

        if action_map.mode not in ("accel", "jerk") or action_map.power != 1.0:
            raise ValueError(
                f"warm_start: the tdc teacher acts through the accel or jerk map with power 1; "
                f"the config's action map is mode={action_map.mode!r}, power={action_map.power}"
            )
        canonical = make_scenario(scenario_family(scenario))
        schedule = canonical.plant()[0]
        if not isinstance(schedule, PaperSinusoid) or canonical.ship:
            raise ValueError(
                f"warm_start: tdc: the teacher reads the paper family's phi0 schedule; "
                f"scenario {scenario!r} has {type(schedule).__name__}"
            )
        h, r, _ = canonical.scales()
        ranges = {k: (lo, hi) for k, lo, hi in canonical.randomization}
        amplitude = ranges.get("ref_amplitude_scale", (1.0, 1.0))
        offsets = ranges.get("phi0_offset", (schedule.offset, schedule.offset))
        # H = max(amplitude, heading_scale) (the scenario's scales): the geometric middle of its
        # range where the amplitude exceeds the heading scale.
        top = max(amplitude[1] * h, canonical.heading_scale)
        heading = float(np.sqrt(canonical.heading_scale * top))
        return cls(
            cfg["kp"],
            cfg["kd"],
            cfg["rate_limit"],
            cfg["rate_cap"],
            cfg["tdc"],
            action_map.scale,
            canonical.rudder_max,
            canonical.dt,
            h,
            r,
            schedule.level,
            heading,
            offsets,
            action_map.mode,
            width,
        )

    def gain(self, now: np.ndarray, rate: np.ndarray) -> np.ndarray:
        """``g_hat`` of every row from the current observations and their rates."""
        # Reference phase rate from the (rate, acceleration) entries (cos, -sin) of the phase.
        before = now - rate * self.dt
        omega = (now[:, 3] * before[:, 4] - before[:, 3] * now[:, 4]) / self.dt
        norm = np.maximum(now[:, 3] ** 2 + now[:, 4] ** 2, 1e-6)
        rh = (now[:, 3] * rate[:, 2] + omega * now[:, 2] * -now[:, 4]) / norm
        below = rh / np.maximum(omega, 1e-6) < 0.995
        peak_rate = np.maximum(rh * np.where(below, 1.0, self.heading), 1e-3)
        # phi0 offset: (p - 1 + u)^2 + p'^2 = u^2 with u = 1 / (1 + c).
        p, dp = now[:, 5], rate[:, 5]
        u = ((p - 1.0) ** 2 + dp**2) / np.maximum(2.0 * (1.0 - p), 1e-6)
        offset = np.clip(1.0 / np.maximum(u, 1e-6) - 1.0, *self.offsets)
        top = self.level * (1.0 + offset)
        return self.ratio * self.scale * self.rudder_max * top / peak_rate

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Teacher actions, shape ``(n, 1)``, for history observations ``(n, depth * width)``."""
        obs = np.asarray(obs, dtype=np.float64)
        w = self.width
        if obs.shape[1] < 2 * w:
            raise ValueError("warm_start: the tdc teacher needs observation_history >= 2")
        now, rate = obs[:, :w], obs[:, w : 2 * w]
        # The jerk map adds to the applied rudder itself; the accel map needs it in its units.
        frac = np.maximum(np.abs(now[:, 5]), 1e-3)
        a_last = 0.0 if self.mode == "jerk" else now[:, 6] * frac / self.scale
        kq = self.kp * self.heading_scale / self.rate_obs_scale
        limit = self.rate_limit / self.rate_obs_scale
        wanted = np.clip(-(kq / self.kd) * now[:, 0], -limit, limit)
        target = np.clip(now[:, 3] + wanted, -self.rate_cap, self.rate_cap) - now[:, 3]
        v = -self.kd * (now[:, 1] - target)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = a_last + (v - rate[:, 1]) / self.gain(now, rate)
        fresh = ~np.any(rate != 0.0, axis=1)
        return np.clip(np.where(fresh, 0.0, a), -1.0, 1.0)[:, None]


def settings(entry: Any) -> dict[str, float]:
    """The ``warm_start`` entry with defaults filled in; ``ValueError`` naming a bad key."""
    if not isinstance(entry, dict):
        raise ValueError(f"warm_start: must be a mapping with keys from {', '.join(DEFAULTS)}")
    unknown = sorted(set(entry) - set(DEFAULTS))
    if unknown:
        raise ValueError(f"warm_start: unknown key(s) {unknown}; allowed: {', '.join(DEFAULTS)}")
    out = {**DEFAULTS, **entry}
    for key, value in out.items():
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not value >= 0:
            raise ValueError(f"warm_start: {key}={value!r}: must be a number >= 0")
        if not np.isfinite(value):
            raise ValueError(f"warm_start: {key}={value!r}: must be finite")
    for key in ("steps", "n_envs", "epochs", "batch_size"):
        if out[key] < 1 or out[key] != int(out[key]):
            raise ValueError(f"warm_start: {key}={out[key]!r}: must be an integer >= 1")
    for key in ("dagger", "start_steps", "start_weight"):
        if out[key] != int(out[key]):
            raise ValueError(f"warm_start: {key}={out[key]!r}: must be an integer >= 0")
    return out


def check_horizon(scenario: str, horizon: float) -> None:
    """``ValueError`` unless ``horizon`` s spans phi0's range of a full episode: the observation's
    phi0 entry is phi0 over its maximum on the episode's horizon, so a shorter window must not
    change that maximum (on the paper case: at least one period of phi0, 2 pi s)."""
    from ship_course_env.scenarios import make_scenario, scenario_family

    canonical = make_scenario(scenario_family(scenario))
    schedule = canonical.plant()[0]
    full, short = schedule.min_max(canonical.horizon), schedule.min_max(horizon)
    if not np.allclose(full, short, rtol=1e-3) or horizon > canonical.horizon:
        raise ValueError(
            f"warm_start: horizon={horizon}: must lie in (0, {canonical.horizon}] and span phi0's "
            f"range over the episode ({full[0]:.4g} to {full[1]:.4g}; {horizon} s gives "
            f"{short[0]:.4g} to {short[1]:.4g}), or be 0 (the training episodes' horizon)"
        )


def check_entry(entry: Any) -> str | None:
    """Config check (``config.ZOO_KEYS``): None, or what is wrong with the entry."""
    try:
        settings(entry)
    except ValueError as exc:
        return str(exc).removeprefix("warm_start: ")
    return None


@dataclass
class Rollouts:
    """Teacher rollouts, flattened over steps and envs (``n`` samples)."""

    obs: np.ndarray  # (n, 8) observations
    targets: np.ndarray  # (n, 1) the teacher's clean actions there
    returns: np.ndarray  # (n,) discounted returns-to-go of the executed actions (NaN: unknown)
    executed: np.ndarray  # (n, 1) the actions taken (the teacher's, perturbed in half the envs)
    rewards: np.ndarray  # (n,)
    next_obs: np.ndarray  # (n, 8) the next observation (the ended episode's last one at an end)
    dones: np.ndarray  # (n,) an episode ended (crash or horizon)
    timeouts: np.ndarray  # (n,) it ended at the horizon, not by a crash
    ages: np.ndarray  # (n,) steps since the episode's reset (0: its first observation)
    crashes: int = 0

    def repeated_starts(self, steps: int, weight: int) -> np.ndarray:
        """Row indices with every row of an episode's first ``steps`` repeated ``weight`` times
        (the start from rest is a sliver of the samples and where a clone crashes soonest)."""
        rows = np.arange(len(self.obs))
        if weight <= 1 or steps <= 0:
            return rows
        early = rows[self.ages < steps]
        return np.concatenate([rows, np.repeat(early, weight - 1)])


def collect(
    venv: Any,
    teacher: Callable[[np.ndarray], np.ndarray],
    steps: int,
    noise: float,
    gamma: float,
    seed: int,
    actor: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Rollouts:
    """Teacher rollouts on ``venv`` (an SB3 VecEnv taking learner actions): ``steps`` decisions
    of each env. Half the envs act noise-free (the teacher's own states), half with the action
    perturbed by ``noise`` (states nearby that the student reaches once its actions deviate:
    DART, Laskey et al. 2017); the targets are always the teacher's clean actions. With
    ``actor`` (the student) the student acts instead and the teacher only labels the states it
    reaches (DAgger, Ross et al. 2011)."""
    rng = np.random.default_rng(seed)
    obs = venv.reset()
    n, width = venv.num_envs, obs.shape[1]
    shape = (steps, n)
    all_obs, next_obs = np.empty((*shape, width), np.float32), np.empty((*shape, width), np.float32)
    targets, executed = np.empty((*shape, 1), np.float32), np.empty((*shape, 1), np.float32)
    rewards, dones, timeouts = np.empty(shape), np.empty(shape, bool), np.zeros(shape, bool)
    ages, age = np.empty(shape, np.int64), np.zeros(n, np.int64)
    sigma = np.where(np.arange(n) % 2 == 0, 0.0, noise)[:, None]
    for k in range(steps):
        ages[k] = age
        a = teacher(obs)
        all_obs[k], targets[k] = obs, a
        acted = a if actor is None else np.asarray(actor(obs), dtype=np.float32).reshape(a.shape)
        executed[k] = np.clip(acted + sigma * rng.standard_normal(a.shape), -1.0, 1.0)
        obs, rewards[k], dones[k], infos = venv.step(executed[k])
        next_obs[k] = obs
        for i in np.flatnonzero(dones[k]):
            next_obs[k, i] = infos[i]["terminal_observation"]
            timeouts[k, i] = bool(infos[i].get("TimeLimit.truncated", False))
        age = np.where(dones[k], 0, age + 1)
    # Returns-to-go, cut at each episode end. A crash ends the return; at the horizon or the
    # collection's end the return goes on unseen (training bootstraps at the horizon), so where
    # such an end follows within ``tail`` steps (the remainder would weigh more than 1e-3 of the
    # return) the targets are NaN (not fitted).
    tail = int(np.ceil(np.log(1e-3) / np.log(gamma))) if gamma < 1 else steps
    returns = np.full(shape, np.nan)
    running, to_end, crash_next = np.zeros(n), np.zeros(n), np.zeros(n, dtype=bool)
    for k in range(steps - 1, -1, -1):
        running = np.where(dones[k], rewards[k], rewards[k] + gamma * running)
        to_end = np.where(dones[k], 0, to_end + 1)
        crash_next = np.where(dones[k], ~timeouts[k], crash_next)
        returns[k] = np.where(crash_next | (to_end + 1 >= tail), running, np.nan)
    return Rollouts(
        all_obs.reshape(-1, width),
        targets.reshape(-1, 1),
        returns.reshape(-1),
        executed.reshape(-1, 1),
        rewards.reshape(-1),
        next_obs.reshape(-1, width),
        dones.reshape(-1),
        timeouts.reshape(-1),
        ages.reshape(-1),
        crashes=int((dones & ~timeouts).sum()),
    )


def concat(a: Rollouts, b: Rollouts) -> Rollouts:
    """Two collections as one (PPO's clone: rows need not be step-major)."""
    fields = (
        "obs",
        "targets",
        "returns",
        "executed",
        "rewards",
        "next_obs",
        "dones",
        "timeouts",
        "ages",
    )
    joined = {f: np.concatenate([getattr(a, f), getattr(b, f)]) for f in fields}
    return Rollouts(**joined, crashes=a.crashes + b.crashes)


def _teacher(
    scenario: str, action_map: ActionMap, cfg: dict[str, float]
) -> ObservationPD | ObservationTDC:
    if cfg["tdc"] > 0:
        return ObservationTDC.for_scenario(scenario, action_map, cfg)
    return ObservationPD.for_scenario(
        scenario,
        action_map,
        cfg["kp"],
        cfg["kd"],
        cfg["rate_scale"],
        cfg["rate_limit"],
        cfg["rate_cap"],
    )


def _freeze_statistics(model: Any, data: Rollouts) -> Any:
    """The model's VecNormalize (None: none), its observation statistics set to the teacher
    rollouts' and frozen when it normalizes observations."""
    vecnorm = model.get_vec_normalize_env()
    if vecnorm is not None and vecnorm.norm_obs:
        # The policy reads normalized observations: their statistics are the teacher rollouts',
        # frozen from here on (running ones would move the inputs the clone was fitted on).
        vecnorm.obs_rms.mean = data.obs.mean(axis=0).astype(np.float64)
        vecnorm.obs_rms.var = data.obs.var(axis=0).astype(np.float64)
        vecnorm.obs_rms.count = float(len(data.obs))
        vecnorm.training = False
    return vecnorm


def _fit(model: Any, vecnorm: Any, data: Rollouts, cfg: dict[str, float], seed: int) -> dict:
    """:func:`clone` on ``data`` as the policy reads it, episode starts weighted."""
    scaled = vecnorm is not None and vecnorm.norm_obs
    inputs = vecnorm.normalize_obs(data.obs) if scaled else data.obs
    rows = data.repeated_starts(int(cfg["start_steps"]), int(cfg["start_weight"]))
    return clone(model, inputs[rows], data.targets[rows], data.returns[rows], cfg, seed)


def _corner(scenario: str) -> dict[str, Any]:
    from ship_course_env.scenarios import randomized_variant, singular_corner

    return singular_corner(randomized_variant(scenario))


def _student(model: Any, vecnorm: Any) -> Callable[[np.ndarray], np.ndarray]:
    """The model's deterministic action on raw observations (normalized as in training)."""

    def act(obs: np.ndarray) -> np.ndarray:
        x = vecnorm.normalize_obs(obs) if vecnorm is not None and vecnorm.norm_obs else obs
        return model.policy.predict(x, deterministic=True)[0]

    return act


def _collect_in(
    make_venv: Callable[[int, int, dict[str, Any]], Any],
    n_envs: int,
    venv_seed: int,
    overrides: dict[str, Any],
    teacher: Callable[[np.ndarray], np.ndarray],
    cfg: dict[str, float],
    gamma: float,
    seed: int,
    actor: Callable[[np.ndarray], np.ndarray] | None = None,
) -> Rollouts:
    venv = make_venv(n_envs, venv_seed, overrides)
    try:
        return collect(venv, teacher, int(cfg["steps"]), cfg["noise"], gamma, seed, actor)
    finally:
        venv.close()


def warm_up_critic(model: Any, data: Rollouts, gradient_steps: int) -> None:
    """SAC: the teacher's transitions into the replay buffer, then ``gradient_steps`` of SAC's
    own updates with the actor restored afterwards, so fine-tuning starts from a critic fitted to
    the cloned policy's neighbourhood instead of a random one (which would drag the actor away
    in the first updates)."""
    import copy

    from stable_baselines3.common.logger import Logger

    buffer, n = model.replay_buffer, model.n_envs  # rows are step-major: one step of n envs
    for i in range(0, len(data.obs) - n + 1, n):
        rows = slice(i, i + n)
        infos = [{"TimeLimit.truncated": bool(t)} for t in data.timeouts[rows]]
        buffer.add(
            data.obs[rows],
            data.next_obs[rows],
            data.executed[rows],
            data.rewards[rows],
            data.dones[rows],
            infos,
        )
    if gradient_steps <= 0:
        return
    actor = copy.deepcopy(model.actor.state_dict())
    model.set_logger(Logger(folder=None, output_formats=[]))  # learn() sets the run's own
    model.train(gradient_steps=gradient_steps, batch_size=model.batch_size)
    model.actor.load_state_dict(actor)
    model.actor.optimizer.state.clear()


def clone(
    model: Any,
    obs: np.ndarray,
    targets: np.ndarray,
    returns: np.ndarray,
    cfg: dict[str, float],
    seed: int,
) -> dict[str, float]:
    """Fit the model's deterministic action to ``targets`` (mean squared error), and PPO's
    value function to ``returns`` where known (SAC: the actor's log std to ``SAC_LOG_STD``);
    returns the last batch's losses (``aux``: the value or log-std term)."""
    import torch as th

    policy = model.policy
    gen = th.Generator().manual_seed(seed)
    x = th.as_tensor(obs, dtype=th.float32)
    y = th.as_tensor(targets, dtype=th.float32)
    ret = th.as_tensor(returns, dtype=th.float32)
    is_ppo = hasattr(policy, "value_net")
    params = list(policy.parameters()) if is_ppo else list(policy.actor.parameters())
    opt = th.optim.Adam(params, lr=float(cfg["learning_rate"]))
    batch, losses = int(cfg["batch_size"]), {"action_mse": float("nan"), "aux": 0.0}
    policy.set_training_mode(True)
    for _ in range(int(cfg["epochs"])):
        order = th.randperm(len(x), generator=gen)
        for start in range(0, len(x), batch):
            idx = order[start : start + batch]
            loss_a, loss_v = _losses(policy, is_ppo, x[idx], y[idx], ret[idx], bool(cfg["value"]))
            opt.zero_grad()
            (loss_a + loss_v).backward()
            opt.step()
            losses = {"action_mse": float(loss_a.detach()), "aux": float(loss_v.detach())}
    policy.set_training_mode(False)
    return losses


def _losses(
    policy: Any, is_ppo: bool, x: Any, y: Any, ret: Any, fit_value: bool
) -> tuple[Any, Any]:
    """Action MSE of the deterministic policy and, for PPO, the value MSE on known returns."""
    import torch as th

    if not is_ppo:
        # SAC: the squashed mean to the target (kept inside the tanh's range), and the log std to
        # SAC_LOG_STD: an untrained actor's std of about 1 would explore at full authority.
        mean, log_std, _ = policy.actor.get_action_dist_params(x)
        loss_a = th.mean((th.tanh(mean) - th.clamp(y, -0.995, 0.995)) ** 2)
        return loss_a, 1e-2 * th.mean((log_std - SAC_LOG_STD) ** 2)
    features = policy.extract_features(x, policy.pi_features_extractor)
    latent_pi, latent_vf = policy.mlp_extractor(features)
    loss_a = th.mean((policy.action_net(latent_pi) - y) ** 2)
    known = ~th.isnan(ret)
    if not fit_value or not bool(known.any()):
        return loss_a, th.zeros(())
    value = policy.value_net(latent_vf).squeeze(-1)
    # Scaled so a value error of the returns' own size weighs like a full-range action error.
    scale = th.clamp(ret[known].abs().mean(), min=1.0)
    return loss_a, th.mean(((value[known] - ret[known]) / scale) ** 2)


def warm_start(
    model: Any,
    make_venv: Callable[[int, int, dict[str, Any]], Any],
    scenario: str,
    action_map: ActionMap,
    entry: dict[str, Any],
    gamma: float,
    seed: int,
) -> dict[str, Any]:
    """Clone the teacher into ``model`` (in place); the record for the run's metadata.

    ``make_venv(n_envs, seed, overrides)`` builds the collection envs (the training scenario,
    its env overrides updated by ``overrides``, and the action map, seeded apart from the
    training envs). A ``horizon`` shorter than the training episodes' gives more episode starts
    (the transient from rest, where the clone's errors crash soonest) in the same samples.
    """
    import time

    cfg = settings(entry)
    overrides = {"horizon": cfg["horizon"]} if cfg["horizon"] > 0 else {}
    if overrides:
        check_horizon(scenario, cfg["horizon"])
    teacher = _teacher(scenario, action_map, cfg)
    started = time.process_time()
    # SAC's replay buffer takes one step of all its envs at a time: collect with as many.
    n_envs = int(model.n_envs if hasattr(model, "replay_buffer") else cfg["n_envs"])
    corner = round(cfg["singular"] * n_envs)
    if (corner or cfg["dagger"]) and hasattr(model, "replay_buffer"):
        raise ValueError(
            "warm_start: singular, dagger: PPO only (SAC's buffer takes its envs' steps)"
        )
    pinned = {**overrides, **_corner(scenario)} if corner else {}

    def gather(round_: int, actor: Callable[[np.ndarray], np.ndarray] | None) -> Rollouts:
        base = 7_000 + 64 * seed + 100_000 * round_
        data = _collect_in(make_venv, n_envs, base, overrides, teacher, cfg, gamma, seed, actor)
        if corner:
            # More of phi0's near-singular corner than the training distribution holds: there a
            # clone's errors crash soonest (the teacher's do not).
            extra = _collect_in(make_venv, corner, base + 2_000, pinned, teacher, cfg, gamma,
                                seed, actor)  # fmt: skip
            data = concat(data, extra)
        return data

    data = gather(0, None)
    teacher_crashes = data.crashes
    vecnorm = _freeze_statistics(model, data)
    losses = _fit(model, vecnorm, data, cfg, seed)
    student_crashes = []
    for round_ in range(1, int(cfg["dagger"]) + 1):
        # The clone acts, the teacher labels; the clone is refitted on everything so far.
        more = gather(round_, _student(model, vecnorm))
        student_crashes.append(more.crashes)
        data = concat(data, more)
        losses = _fit(model, vecnorm, data, cfg, seed + round_)
    if hasattr(model, "replay_buffer"):
        warm_up_critic(model, data, int(cfg["critic_steps"]))
    return {
        "label": TDC_LABEL if isinstance(teacher, ObservationTDC) else LABEL,
        "teacher": asdict(teacher),
        "settings": cfg,
        "samples": len(data.obs),
        "teacher_crashes": teacher_crashes,
        "student_crashes": student_crashes,
        "losses": losses,
        "cpu_s": round(time.process_time() - started, 1),
    }
