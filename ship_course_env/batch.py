"""A batch of ships: per-ship parameters and state, stepped by the dynamics core.

The single env is a batch of one and the vector env a batch of N, so both run exactly this code
(and env ``i`` of a vector env reproduces a single env with the same seed and scenario). Per-ship
parameters are packed in one float array (columns ``C_*``) to keep the compiled calls cheap.

Random numbers: each ship owns a ``numpy.random.Generator``. Disturbance and sensor noise are drawn
from it in chunks of ``NOISE_CHUNK`` steps (four standard normals a step: wave input, wind, yaw
sensor, yaw-rate sensor), and only for ships whose scenario has noise.
"""

from __future__ import annotations

import math

import numba
import numpy as np

from . import references, schedules
from .disturbances import stationary_wave_state, wave_input_gain
from .dynamics import RUDDER, STATE_SIZE, WAVE_POS, WAVE_VEL, YAW, YAW_RATE, advance
from .references import reference_at
from .scenarios import Scenario
from .schedules import phi0_at

# Float parameter columns.
(
    C_GAIN0,
    C_GAIN1,
    C_GAIN2,
    C_PHI1,
    C_PHI2,
    C_RUDDER_MAX,
    C_RATE_LIMIT,
    C_SERVO,
    C_RATE_SCALE,
    C_WAVE_OMEGA,
    C_WAVE_DAMPING,
    C_WAVE_STD,
    C_WIND_STD,
    C_WIND_TC,
    C_YAW_NOISE,
    C_RATE_NOISE,
    C_CRASH,
    C_SIGMA,
    C_SURVIVAL,
    C_PENALTY,
    C_H,
    C_R,
    C_A,
    C_PHI0_SCALE,
) = range(24)
C_PHI0_PAR = 24
C_REF_PAR = C_PHI0_PAR + schedules.N_PARAMS
N_COLUMNS = C_REF_PAR + references.N_PARAMS
# Integer parameter columns.
I_PHI0_KIND, I_REF_KIND, I_HAS_NOISE = 0, 1, 2

OBS_SIZE = 8
OBS_BOUND = 10.0
# Measurement columns written by ``measure``.
(
    M_YAW,
    M_RATE,
    M_REF,
    M_REF1,
    M_REF2,
    M_REF3,
    M_PHI0,
    M_PHI0_DOT,
    M_ERROR,
    M_ERROR_TRUE,
    M_REWARD,
) = range(11)
N_MEASURE = 11
NOISE_CHUNK = 256


@numba.njit(cache=True)
def _step_wind(wind: np.ndarray, params: np.ndarray, noise: np.ndarray, dt: float) -> None:
    for i in range(wind.shape[0]):
        std = params[i, C_WIND_STD]
        if std > 0.0:
            decay = math.exp(-dt / params[i, C_WIND_TC])
            wind[i] = decay * wind[i] + std * math.sqrt(1.0 - decay * decay) * noise[i, 1]


@numba.njit(cache=True)
def measure(
    state: np.ndarray,
    t: np.ndarray,
    params: np.ndarray,
    iparams: np.ndarray,
    noise: np.ndarray,
    crashed: np.ndarray,
    last_action: np.ndarray,
    out: np.ndarray,
    obs: np.ndarray,
) -> None:
    """Sensors, reference, ``phi0``, reward and the scaled observation of every ship.

    The reward uses the true heading error (see :mod:`ship_course_env.reward`); the observation
    and the measured yaw/yaw rate carry sensor noise. Observations are clipped to ``+-OBS_BOUND``.
    """
    for i in range(state.shape[0]):
        p = params[i]
        yaw = state[i, YAW] + p[C_YAW_NOISE] * noise[i, 2]
        rate = state[i, YAW_RATE] + p[C_RATE_NOISE] * noise[i, 3]
        y, y1, y2, y3 = reference_at(iparams[i, I_REF_KIND], p[C_REF_PAR:], t[i])
        phi0, phi0_dot = phi0_at(iparams[i, I_PHI0_KIND], p[C_PHI0_PAR:C_REF_PAR], t[i])
        err_true = state[i, YAW] - y
        frac = state[i, RUDDER] / p[C_RUDDER_MAX]
        if crashed[i]:
            reward = 0.0
        else:
            z = err_true / p[C_SIGMA]
            track = math.exp(-min(z * z, 700.0))
            reward = p[C_SURVIVAL] + (1.0 - p[C_SURVIVAL]) * track - p[C_PENALTY] * frac * frac
        o = out[i]
        o[M_YAW], o[M_RATE], o[M_REF], o[M_REF1], o[M_REF2], o[M_REF3] = yaw, rate, y, y1, y2, y3
        o[M_PHI0], o[M_PHI0_DOT], o[M_ERROR], o[M_ERROR_TRUE] = phi0, phi0_dot, yaw - y, err_true
        o[M_REWARD] = reward
        h, r, a = p[C_H], p[C_R], p[C_A]
        feats = (
            (yaw - y) / h,
            (rate - y1) / r,
            y / h,
            y1 / r,
            y2 / a,
            phi0 / p[C_PHI0_SCALE],
            frac,
            last_action[i],
        )
        for k in range(OBS_SIZE):
            v = feats[k]
            if not math.isfinite(v):
                v = math.copysign(OBS_BOUND, v) if not math.isnan(v) else 0.0
            obs[i, k] = min(max(v, -OBS_BOUND), OBS_BOUND)


class ShipBatch:
    """State, parameters and noise of ``n`` ships sharing one ``dt`` and substep count."""

    def __init__(self, n: int, dt: float, substeps: int, rate_mode: bool) -> None:
        self.n, self.dt, self.substeps, self.rate_mode = (
            n,
            float(dt),
            int(substeps),
            bool(rate_mode),
        )
        self.state = np.zeros((n, STATE_SIZE))
        self.t = np.zeros(n)
        self.steps = np.zeros(n, dtype=np.int64)
        self.n_steps = np.ones(n, dtype=np.int64)
        self.params = np.zeros((n, N_COLUMNS))
        self.iparams = np.zeros((n, 3), dtype=np.int64)
        self.wind = np.zeros(n)
        self.wave_input = np.zeros(n)
        self.last_action = np.zeros(n)
        self.crashed = np.zeros(n, dtype=np.bool_)
        self.crash_time = np.full(n, np.nan)
        self.measured = np.zeros((n, N_MEASURE))
        self.obs = np.zeros((n, OBS_SIZE))
        self.noise = np.zeros((n, 4))
        self._noise_buffer = np.zeros((n, NOISE_CHUNK, 4))
        self._noise_next = np.full(n, NOISE_CHUNK, dtype=np.int64)
        self.scenarios: list[Scenario | None] = [None] * n
        # Column views made once: slicing on every step costs more than the integration.
        p = self.params
        self._plant_views = (
            self.iparams[:, I_PHI0_KIND],
            p[:, C_PHI0_PAR:C_REF_PAR],
            p[:, C_GAIN0 : C_GAIN2 + 1],
            p[:, C_PHI1],
            p[:, C_PHI2],
            p[:, C_RUDDER_MAX],
            p[:, C_RATE_LIMIT],
            p[:, C_SERVO],
            self.rate_mode,
            p[:, C_RATE_SCALE],
        )

    # ---- episodes -------------------------------------------------------------------------
    def reset_row(self, i: int, scenario: Scenario, rng: np.random.Generator) -> None:
        """Start ship ``i`` on ``scenario`` (already sampled), drawing its initial disturbances."""
        if scenario.dt != self.dt or scenario.substeps != self.substeps:
            raise ValueError("every ship of a batch needs the same dt and substeps")
        schedule, phi1, phi2 = scenario.plant()
        path = scenario.path()
        h, r, a = scenario.scales()
        phi0_min, phi0_max = schedule.min_max(scenario.horizon, n=801)
        p = self.params[i]
        p[:] = 0.0
        p[C_GAIN0 : C_GAIN2 + 1] = 1.0 + np.asarray(scenario.model_error)
        p[C_PHI1], p[C_PHI2] = phi1, phi2
        p[C_RUDDER_MAX] = scenario.rudder_max
        p[C_RATE_LIMIT] = scenario.rudder_rate_max
        p[C_SERVO] = scenario.servo_time_constant
        rate_scale = scenario.rate_action_scale
        if math.isfinite(scenario.rudder_rate_max) and scenario.action_mode == "rate":
            rate_scale = min(rate_scale, scenario.rudder_rate_max)
        p[C_RATE_SCALE] = rate_scale
        p[C_WAVE_OMEGA], p[C_WAVE_DAMPING] = scenario.wave_omega, scenario.wave_damping
        p[C_WAVE_STD], p[C_WIND_STD], p[C_WIND_TC] = (
            scenario.wave_std,
            scenario.wind_std,
            scenario.wind_time_constant,
        )
        p[C_YAW_NOISE], p[C_RATE_NOISE] = scenario.yaw_noise_std, scenario.yaw_rate_noise_std
        p[C_CRASH] = scenario.crash_yaw_rate
        p[C_SIGMA], p[C_SURVIVAL], p[C_PENALTY] = (
            scenario.reward_sigma,
            scenario.survival_bonus,
            scenario.rudder_penalty,
        )
        p[C_H], p[C_R], p[C_A] = h, r, a
        p[C_PHI0_SCALE] = max(abs(phi0_max), abs(phi0_min), 1e-12)
        p[C_PHI0_PAR:C_REF_PAR] = schedule.params()
        p[C_REF_PAR:] = path.params()
        has_noise = (
            scenario.wave_std > 0
            or scenario.wind_std > 0
            or scenario.yaw_noise_std > 0
            or scenario.yaw_rate_noise_std > 0
        )
        self.iparams[i] = schedule.kind, path.kind, int(has_noise)
        self.state[i] = 0.0
        self.state[i, YAW] = scenario.initial_yaw
        self.state[i, YAW_RATE] = scenario.initial_yaw_rate
        self.wind[i] = 0.0
        if scenario.wave_std > 0:
            pos, vel = stationary_wave_state(
                rng, np.array([scenario.wave_std]), np.array([scenario.wave_omega])
            )
            self.state[i, WAVE_POS], self.state[i, WAVE_VEL] = pos[0], vel[0]
        if scenario.wind_std > 0:
            self.wind[i] = scenario.wind_std * rng.standard_normal()
        self.t[i] = 0.0
        self.steps[i] = 0
        self.n_steps[i] = scenario.n_steps
        self.last_action[i] = 0.0
        self.crashed[i] = False
        self.crash_time[i] = np.nan
        self._noise_next[i] = NOISE_CHUNK
        self.scenarios[i] = scenario
        self._draw_noise_row(i, rng)
        measure(
            self.state[i : i + 1],
            self.t[i : i + 1],
            self.params[i : i + 1],
            self.iparams[i : i + 1],
            self.noise[i : i + 1],
            self.crashed[i : i + 1],
            self.last_action[i : i + 1],
            self.measured[i : i + 1],
            self.obs[i : i + 1],
        )

    def _draw_noise_row(self, i: int, rng: np.random.Generator) -> None:
        if not self.iparams[i, I_HAS_NOISE]:
            self.noise[i] = 0.0
            return
        if self._noise_next[i] >= NOISE_CHUNK:
            self._noise_buffer[i] = rng.standard_normal((NOISE_CHUNK, 4))
            self._noise_next[i] = 0
        self.noise[i] = self._noise_buffer[i, self._noise_next[i]]
        self._noise_next[i] += 1

    # ---- stepping -------------------------------------------------------------------------
    def step(self, action: np.ndarray, rngs: list[np.random.Generator]) -> None:
        """Advance every ship by ``dt`` with ``action`` (already clipped to [-1, 1])."""
        self.last_action[:] = action
        noisy = np.flatnonzero(self.iparams[:, I_HAS_NOISE])
        for i in noisy:  # noise for this interval: wave input and wind innovation
            self._draw_noise_row(i, rngs[i])
        if noisy.size:
            _step_wind(self.wind, self.params, self.noise, self.dt)
            p = self.params
            gain = wave_input_gain(
                p[:, C_WAVE_STD], p[:, C_WAVE_OMEGA], p[:, C_WAVE_DAMPING], self.dt
            )
            self.wave_input[:] = gain * self.noise[:, 0]
        advance(
            self.state,
            self.t,
            self.dt,
            self.substeps,
            self.last_action,
            *self._plant_views,
            self.wind,
            self.params[:, C_WAVE_OMEGA],
            self.params[:, C_WAVE_DAMPING],
            self.wave_input,
            self.params[:, C_CRASH],
            self.crash_time,
        )
        crashed_now = ~np.isnan(self.crash_time)
        self.crashed |= crashed_now
        self.steps += 1
        self.t = np.where(crashed_now, self.crash_time, self.steps * self.dt)
        measure(
            self.state,
            self.t,
            self.params,
            self.iparams,
            self.noise,
            self.crashed,
            self.last_action,
            self.measured,
            self.obs,
        )

    def terminated(self) -> np.ndarray:
        return self.crashed.copy()

    def truncated(self) -> np.ndarray:
        return (self.steps >= self.n_steps) & ~self.crashed
