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
from typing import Any

import numba
import numpy as np

from . import paths, schedules
from .disturbances import stationary_wave_state, wave_input_gain
from .dynamics import RUDDER, STATE_SIZE, WAVE_POS, WAVE_VEL, YAW, YAW_RATE, advance
from .paths import reference_at
from .reward import tracking_reward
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
C_WAVE_GAIN = C_REF_PAR + paths.N_PARAMS  # gain on the wave filter's held white noise
N_COLUMNS = C_WAVE_GAIN + 1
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

# Float ``info`` entries in the order the env reports them, filled by the step kernel into one row
# per ship (the single env turns its row into a dict, the vector env its columns into arrays).
# ``crashed`` (bool) comes after ``rudder_max``; ``step`` (int) and ``crash_time`` (on a crash) last.
INFO_CONTRACT_KEYS = (
    "t",
    "yaw",
    "yaw_rate",
    "yaw_ref",
    "yaw_ref_dot",
    "yaw_ref_ddot",
    "yaw_ref_dddot",
    "error",
    "rudder",
    "phi0",
    "phi0_dot",
    "phi1",
    "phi2",
    "rudder_max",
)
INFO_EXTRA_KEYS = (
    "yaw_true",
    "yaw_rate_true",
    "error_true",
    "reward",
    "action",
    "plant_phi1",
    "plant_phi2",
)
INFO_FLOAT_KEYS = INFO_CONTRACT_KEYS + INFO_EXTRA_KEYS
N_CONTRACT = len(INFO_CONTRACT_KEYS)
N_INFO = len(INFO_FLOAT_KEYS)


@numba.njit(cache=True)
def clip_actions(action: np.ndarray, out: np.ndarray) -> bool:
    """Write ``action`` (flat, float32 or float64) clipped to [-1, 1] into ``out``; False if any
    entry is not finite (then the caller raises)."""
    for i in range(action.shape[0]):
        v = float(action[i])
        if not math.isfinite(v):
            return False
        out[i] = min(max(v, -1.0), 1.0)
    return True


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
    info: np.ndarray,
) -> None:
    """Sensors, reference, ``phi0``, reward, the scaled observation and the info row of every ship.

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
            reward = tracking_reward(err_true, frac, p[C_SIGMA], p[C_SURVIVAL], p[C_PENALTY])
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
        values = (
            t[i],
            yaw,
            rate,
            y,
            y1,
            y2,
            y3,
            yaw - y,
            state[i, RUDDER],
            phi0,
            phi0_dot,
            p[C_PHI1],
            p[C_PHI2],
            p[C_RUDDER_MAX],
            state[i, YAW],
            state[i, YAW_RATE],
            err_true,
            reward,
            last_action[i],
            p[C_PHI1] * p[C_GAIN1],
            p[C_PHI2] * p[C_GAIN2],
        )
        row = info[i]
        for k in range(N_INFO):
            row[k] = values[k]


@numba.njit(cache=True)
def _reset_row_kernel(
    i: int,
    yaw: float,
    yaw_rate: float,
    wave_pos: float,
    wave_vel: float,
    wind0: float,
    n_steps0: int,
    first_noise: bool,
    delay: int,
    f: np.ndarray,
    k: np.ndarray,
    crashed: np.ndarray,
    obs: np.ndarray,
    delay_line: np.ndarray,
) -> None:
    # Takes the batch's packed buffers (see ``_packed_views``): one call per reset.
    v = _packed_views(f, k, crashed.shape[0])
    state, t, params, iparams = v[_V_STATE], v[_V_T], v[_V_PARAMS], v[_V_IPARAMS]
    noise, noise_buffer, noise_next = v[_V_NOISE], v[_V_NOISE_BUFFER], v[_V_NOISE_NEXT]
    wind, wave_input, last_action = v[_V_WIND], v[_V_WAVE_INPUT], v[_V_LAST_ACTION]
    crash_time, out, info, applied = v[_V_CRASH_TIME], v[_V_MEASURED], v[_V_INFO], v[_V_APPLIED]
    steps, n_steps, delay_steps, delay_pos = (
        v[_V_STEPS],
        v[_V_N_STEPS],
        v[_V_DELAY_STEPS],
        v[_V_DELAY_POS],
    )
    # Row ``i`` at the start of an episode (its parameters are already set), then ``measure``.
    delay_steps[i] = delay
    delay_pos[i] = 0
    delay_line[i, :] = 0.0
    applied[i] = 0.0
    s = state[i]
    s[:] = 0.0
    s[YAW], s[YAW_RATE], s[WAVE_POS], s[WAVE_VEL] = yaw, yaw_rate, wave_pos, wave_vel
    wind[i] = wind0
    wave_input[i] = 0.0
    t[i] = 0.0
    steps[i] = 0
    n_steps[i] = n_steps0
    last_action[i] = 0.0
    crashed[i] = False
    crash_time[i] = math.nan
    if first_noise:  # the chunk was just refilled by the caller
        for j in range(4):
            noise[i, j] = noise_buffer[i, 0, j]
        noise_next[i] = 1
    else:
        noise[i, :] = 0.0
    j = slice(i, i + 1)
    measure(
        state[j],
        t[j],
        params[j],
        iparams[j],
        noise[j],
        crashed[j],
        last_action[j],
        out[j],
        obs[j],
        info[j],
    )


@numba.njit(cache=True)
def step_kernel(
    action: np.ndarray,
    active: np.ndarray,
    state: np.ndarray,
    t: np.ndarray,
    steps: np.ndarray,
    params: np.ndarray,
    iparams: np.ndarray,
    noise: np.ndarray,
    noise_buffer: np.ndarray,
    noise_next: np.ndarray,
    wind: np.ndarray,
    wave_input: np.ndarray,
    last_action: np.ndarray,
    crashed: np.ndarray,
    crash_time: np.ndarray,
    measured: np.ndarray,
    obs: np.ndarray,
    info: np.ndarray,
    delay_line: np.ndarray,
    delay_steps: np.ndarray,
    delay_pos: np.ndarray,
    applied: np.ndarray,
    dt: float,
    substeps: int,
    rate_mode: bool,
) -> None:
    # One compiled call per step (numba's dispatch costs ~80 ns per argument, the Python-level
    # bookkeeping it replaces cost ~8 us a step): the command delay line, disturbances for this
    # interval, the dynamics core, episode clocks and crashes, then the measurements.
    n = state.shape[0]
    any_noise = False
    for i in range(n):
        last_action[i] = action[i]
        k = delay_steps[i]
        if k > 0:
            # Ring buffer of the last k commands: the one given k steps ago acts now (zero
            # command before the first k steps have passed).
            pos = delay_pos[i]
            applied[i] = delay_line[i, pos]
            delay_line[i, pos] = action[i]
            delay_pos[i] = pos + 1 if pos + 1 < k else 0
        else:
            applied[i] = action[i]
        if iparams[i, I_HAS_NOISE] and active[i]:
            # The chunk was refilled from this ship's generator by the caller when exhausted.
            k = noise_next[i]
            for j in range(4):
                noise[i, j] = noise_buffer[i, k, j]
            noise_next[i] = k + 1
            any_noise = True
    if any_noise:
        _step_wind(wind, params, noise, dt)
        for i in range(n):
            wave_input[i] = params[i, C_WAVE_GAIN] * noise[i, 0]
    advance(
        state,
        t,
        dt,
        substeps,
        applied,
        iparams[:, I_PHI0_KIND],
        params[:, C_PHI0_PAR:C_REF_PAR],
        params[:, C_GAIN0 : C_GAIN2 + 1],
        params[:, C_PHI1],
        params[:, C_PHI2],
        params[:, C_RUDDER_MAX],
        params[:, C_RATE_LIMIT],
        params[:, C_SERVO],
        rate_mode,
        params[:, C_RATE_SCALE],
        wind,
        params[:, C_WAVE_OMEGA],
        params[:, C_WAVE_DAMPING],
        wave_input,
        params[:, C_CRASH],
        crash_time,
    )
    for i in range(n):
        steps[i] += 1
        if math.isnan(crash_time[i]):
            t[i] = steps[i] * dt
        else:
            crashed[i] = True
            t[i] = crash_time[i]
    measure(state, t, params, iparams, noise, crashed, last_action, measured, obs, info)


@numba.njit(cache=True)
def needs_refill(active: np.ndarray, iparams: np.ndarray, noise_next: np.ndarray) -> bool:
    """True when an active ship with noise has used up its chunk (see ``ShipBatch.refill``)."""
    for i in range(active.shape[0]):
        if active[i] and iparams[i, I_HAS_NOISE] != 0 and noise_next[i] >= NOISE_CHUNK:
            return True
    return False


#: Codes of ``record_step``'s ``end`` array.
END_CRASH, END_HORIZON = 1, 2


@numba.njit(cache=True)
def record_step(
    k: int,
    active: np.ndarray,
    info: np.ndarray,
    crashed: np.ndarray,
    steps: np.ndarray,
    n_steps: np.ndarray,
    rec: np.ndarray,
    rec_cols: np.ndarray,
    length: np.ndarray,
    end: np.ndarray,
    ships: np.ndarray,
) -> int:
    """Record step ``k`` of the active rows and end the finished ones; returns the active count.

    Row ``i`` is ship ``ships[i]`` of the records: ``rec[c, ship, k] = info[i, rec_cols[c]]``,
    ``length[ship]`` and ``end[ship]`` (``END_CRASH`` or ``END_HORIZON``).
    """
    alive = 0
    for i in range(active.shape[0]):
        if not active[i]:
            continue
        ship = ships[i]
        for c in range(rec_cols.shape[0]):
            rec[c, ship, k] = info[i, rec_cols[c]]
        length[ship] = k + 1
        if crashed[i]:
            active[i] = False
            end[ship] = END_CRASH
        elif steps[i] >= n_steps[i]:
            active[i] = False
            end[ship] = END_HORIZON
        else:
            alive += 1
    return alive


# ---- packed storage ---------------------------------------------------------------------------
# A batch keeps its per-ship float arrays in one buffer and its int arrays in another, each array
# a C-contiguous view of its block (ship-major inside it). The single env's step and reset then
# pass the two buffers to the compiled code instead of ~20 arrays: numba's dispatch costs about
# 0.3 us per array argument, and a crashing learner steps and resets at nearly every env step.
#: Float and int fields in buffer order, with their per-ship shapes (``_packed_views`` order).
_FLOAT_FIELDS = (
    ("state", (STATE_SIZE,)),
    ("t", ()),
    ("params", (N_COLUMNS,)),
    ("noise", (4,)),
    ("_noise_buffer", (NOISE_CHUNK, 4)),
    ("wind", ()),
    ("wave_input", ()),
    ("last_action", ()),
    ("crash_time", ()),
    ("measured", (N_MEASURE,)),
    ("info", (N_INFO,)),
    ("applied", ()),
)
_INT_FIELDS = (
    ("steps", ()),
    ("n_steps", ()),
    ("iparams", (3,)),
    ("_noise_next", ()),
    ("delay_steps", ()),
    ("_delay_pos", ()),
)
_FLOATS_PER_SHIP = sum(math.prod(shape) for _, shape in _FLOAT_FIELDS)
_INTS_PER_SHIP = sum(math.prod(shape) for _, shape in _INT_FIELDS)


@numba.njit(cache=True)
def _packed_views(f: np.ndarray, k: np.ndarray, n: int) -> tuple:
    """The views of the float buffer ``f`` and the int buffer ``k`` of ``n`` ships, in the order
    of ``_FLOAT_FIELDS`` then ``_INT_FIELDS`` (a test checks that they tile both buffers)."""
    o = 0
    state = f[o : o + n * STATE_SIZE].reshape((n, STATE_SIZE))
    o += n * STATE_SIZE
    t = f[o : o + n]
    o += n
    params = f[o : o + n * N_COLUMNS].reshape((n, N_COLUMNS))
    o += n * N_COLUMNS
    noise = f[o : o + n * 4].reshape((n, 4))
    o += n * 4
    noise_buffer = f[o : o + n * NOISE_CHUNK * 4].reshape((n, NOISE_CHUNK, 4))
    o += n * NOISE_CHUNK * 4
    wind = f[o : o + n]
    wave_input = f[o + n : o + 2 * n]
    last_action = f[o + 2 * n : o + 3 * n]
    crash_time = f[o + 3 * n : o + 4 * n]
    o += 4 * n
    measured = f[o : o + n * N_MEASURE].reshape((n, N_MEASURE))
    o += n * N_MEASURE
    info = f[o : o + n * N_INFO].reshape((n, N_INFO))
    o += n * N_INFO
    applied = f[o : o + n]
    steps = k[0:n]
    n_steps = k[n : 2 * n]
    iparams = k[2 * n : 5 * n].reshape((n, 3))
    noise_next = k[5 * n : 6 * n]
    delay_steps = k[6 * n : 7 * n]
    delay_pos = k[7 * n : 8 * n]
    return (
        state,
        t,
        params,
        noise,
        noise_buffer,
        wind,
        wave_input,
        last_action,
        crash_time,
        measured,
        info,
        applied,
        steps,
        n_steps,
        iparams,
        noise_next,
        delay_steps,
        delay_pos,
    )


# Positions in ``_packed_views``' tuple (constants, so the compiled code indexes it statically).
(
    _V_STATE,
    _V_T,
    _V_PARAMS,
    _V_NOISE,
    _V_NOISE_BUFFER,
    _V_WIND,
    _V_WAVE_INPUT,
    _V_LAST_ACTION,
    _V_CRASH_TIME,
    _V_MEASURED,
    _V_INFO,
    _V_APPLIED,
    _V_STEPS,
    _V_N_STEPS,
    _V_IPARAMS,
    _V_NOISE_NEXT,
    _V_DELAY_STEPS,
    _V_DELAY_POS,
) = range(len(_FLOAT_FIELDS) + len(_INT_FIELDS))


@numba.njit(cache=True)
def _kernel_views(v: tuple, crashed: np.ndarray, obs: np.ndarray) -> tuple:
    # The arrays both kernels take in ``_KERNEL_ARRAY_NAMES`` order, from the packed views.
    return (
        v[_V_PARAMS],
        v[_V_IPARAMS],
        v[_V_NOISE],
        v[_V_NOISE_BUFFER],
        v[_V_NOISE_NEXT],
        v[_V_WIND],
        v[_V_WAVE_INPUT],
        v[_V_LAST_ACTION],
        crashed,
        v[_V_CRASH_TIME],
        v[_V_MEASURED],
        obs,
        v[_V_INFO],
    )


@numba.njit(cache=True)
def _step_packed(
    action: np.ndarray,
    active: np.ndarray,
    f: np.ndarray,
    k: np.ndarray,
    crashed: np.ndarray,
    obs: np.ndarray,
    delay_line: np.ndarray,
    dt: float,
    substeps: int,
    rate_mode: bool,
) -> None:
    # ``step_kernel`` on the views of the packed buffers (the same compiled code and memory).
    v = _packed_views(f, k, crashed.shape[0])
    step_kernel(
        action,
        active,
        v[_V_STATE],
        v[_V_T],
        v[_V_STEPS],
        *_kernel_views(v, crashed, obs),
        delay_line,
        v[_V_DELAY_STEPS],
        v[_V_DELAY_POS],
        v[_V_APPLIED],
        dt,
        substeps,
        rate_mode,
    )


# The arrays both compiled kernels take, in their order (``ShipBatch._bind_step_arguments``).
_KERNEL_ARRAY_NAMES = (
    "params",
    "iparams",
    "noise",
    "_noise_buffer",
    "_noise_next",
    "wind",
    "wave_input",
    "last_action",
    "crashed",
    "crash_time",
    "measured",
    "obs",
    "info",
)
# Every per-ship array of a batch (``ShipBatch.take`` copies their rows).
_ROW_ARRAYS = (
    *_KERNEL_ARRAY_NAMES,
    "state",
    "t",
    "steps",
    "n_steps",
    "delay_steps",
    "_delay_pos",
    "_delay_line",
    "applied",
)


class ShipBatch:
    """State, parameters and noise of ``n`` ships sharing one ``dt`` and substep count."""

    def __init__(self, n: int, dt: float, substeps: int, rate_mode: bool) -> None:
        self.n, self.dt, self.substeps, self.rate_mode = (
            n,
            float(dt),
            int(substeps),
            bool(rate_mode),
        )
        # The float and int arrays are views of two buffers (see ``_FLOAT_FIELDS``): state,
        # clocks, parameters, noise, disturbances, measurements, the info row (one row of float
        # values per ship, in ``INFO_FLOAT_KEYS`` order), the command delay's steps and position.
        self._floats = np.zeros(n * _FLOATS_PER_SHIP)
        self._ints = np.zeros(n * _INTS_PER_SHIP, dtype=np.int64)
        views = _packed_views(self._floats, self._ints, n)
        for (name, _), view in zip(_FLOAT_FIELDS + _INT_FIELDS, views, strict=True):
            setattr(self, name, view)
        self.n_steps[:] = 1
        self.crash_time[:] = np.nan
        self._noise_next[:] = NOISE_CHUNK
        self.crashed = np.zeros(n, dtype=np.bool_)
        # float32, the observation space's dtype: the kernel writes it, the envs hand out copies.
        self.obs = np.zeros((n, OBS_SIZE), dtype=np.float32)
        # The command delay line (``action_delay``): ``delay_steps[i]`` slots of row ``i`` are
        # used; the width grows to the longest delay a reset asks for.
        self._delay_line = np.zeros((n, 1))
        self._any_noise = False
        self._all_active = np.ones(n, dtype=np.bool_)
        self._bind_step_arguments()
        # Per row, the scenario object its parameters were set from, and what a reset takes
        # from it (initial yaw and yaw rate, steps per episode, delay steps, noise or not): both
        # set together, so a row whose scenario is the one asked for has both up to date.
        self.scenarios: list[Scenario | None] = [None] * n
        self._starts: list[tuple[Any, ...]] = [()] * n

    # ---- episodes -------------------------------------------------------------------------
    def reset_row(self, i: int, scenario: Scenario, rng: np.random.Generator) -> None:
        """Start ship ``i`` on ``scenario`` (already sampled), drawing its initial disturbances."""
        # The parameter rows depend on the scenario only and steps never write them: a row
        # reset again with the same (frozen) scenario object keeps them (a fixed scenario's
        # reset then costs ~10 us instead of ~40 us; crashing learners reset very often).
        if self.scenarios[i] is not scenario:
            if scenario.dt != self.dt or scenario.substeps != self.substeps:
                raise ValueError("every ship of a batch needs the same dt and substeps")
            self._set_parameters(i, scenario)
            self._set_row_scenario(i, scenario)
        yaw, yaw_rate, n_steps, k, has_noise = self._starts[i]
        # A batch keeps checking for noise once any ship had some (cheap; never wrong).
        self._any_noise = has_noise if self.n == 1 else (self._any_noise or has_noise)
        wave_pos = wave_vel = wind = 0.0
        if has_noise:  # draws in this order from the ship's generator: waves, wind, noise
            if scenario.wave_std > 0:
                pos, vel = stationary_wave_state(
                    rng, np.array([scenario.wave_std]), np.array([scenario.wave_omega])
                )
                wave_pos, wave_vel = pos[0], vel[0]
            if scenario.wind_std > 0:
                wind = scenario.wind_std * rng.standard_normal()
            self._refill(i, rng)
        if k > self._delay_line.shape[1]:
            wider = np.zeros((self.n, k))
            wider[:, : self._delay_line.shape[1]] = self._delay_line
            self._delay_line = wider
            self._bind_step_arguments()
        # Clear the row's state, clocks, crash flags and command delay line, take its first
        # noise row and measure, in one compiled call (the same writes in Python cost ~5 us).
        _reset_row_kernel(
            i,
            yaw,
            yaw_rate,
            wave_pos,
            wave_vel,
            wind,
            n_steps,
            has_noise,
            k,
            self._floats,
            self._ints,
            self.crashed,
            self.obs,
            self._delay_line,
        )

    def _set_parameters(self, i: int, scenario: Scenario) -> None:
        """Fill row ``i`` of ``params`` and ``iparams`` from ``scenario``."""
        schedule, phi1, phi2 = scenario.plant()
        path = scenario.path()
        h, r, a = scenario.scales()
        phi0_params = schedule.params()
        phi0_min, phi0_max = schedule.min_max(scenario.horizon)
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
        p[C_PHI0_PAR:C_REF_PAR] = phi0_params
        p[C_REF_PAR:C_WAVE_GAIN] = path.params()
        p[C_WAVE_GAIN] = wave_input_gain(
            scenario.wave_std, scenario.wave_omega, scenario.wave_damping, self.dt
        )
        has_noise = (
            scenario.wave_std > 0
            or scenario.wind_std > 0
            or scenario.yaw_noise_std > 0
            or scenario.yaw_rate_noise_std > 0
        )
        self.iparams[i] = schedule.kind, path.kind, int(has_noise)

    # ---- stepping -------------------------------------------------------------------------
    def step(
        self,
        action: np.ndarray,
        rngs: list[np.random.Generator],
        active: np.ndarray | None = None,
    ) -> None:
        """Advance every ship by ``dt`` with ``action`` (already clipped to [-1, 1]).

        Ships with ``active[i] == False`` (an ended episode about to be reset) draw no noise, so
        their generators are untouched; their rows are integrated but must be reset afterwards.
        """
        if active is None:
            active = self._all_active
        if self._any_noise:
            self.refill(rngs, active)
        _step_packed(
            action,
            active,
            self._floats,
            self._ints,
            self.crashed,
            self.obs,
            self._delay_line,
            self.dt,
            self.substeps,
            self.rate_mode,
        )

    def refill(self, rngs: list[np.random.Generator], active: np.ndarray) -> None:
        """Refill the exhausted noise chunks of active ships from their generators.

        The generators live in Python; the kernel then takes this interval's row, so each ship's
        draws do not depend on the batch. Compiled loops that step many times return here when
        :func:`needs_refill` says so.
        """
        if self.n == 1:
            if active[0] and self.iparams[0, I_HAS_NOISE] and self._noise_next[0] >= NOISE_CHUNK:
                self._refill(0, rngs[0])
            return
        empty = (self._noise_next >= NOISE_CHUNK) & (self.iparams[:, I_HAS_NOISE] != 0)
        empty &= active
        for i in np.flatnonzero(empty):
            self._refill(i, rngs[i])

    def take(self, rows: np.ndarray) -> ShipBatch:
        """A new batch of the ships ``rows`` (copies of their rows, in that order).

        Used to drop ended ships from a batch mid-run; the generators stay with the caller.
        """
        rows = np.asarray(rows, dtype=np.int64)
        new = ShipBatch(len(rows), self.dt, self.substeps, self.rate_mode)
        new._delay_line = self._delay_line[rows].copy()
        for name in _ROW_ARRAYS:
            if name != "_delay_line":
                getattr(new, name)[...] = getattr(self, name)[rows]
        new._bind_step_arguments()
        new._any_noise = self._any_noise
        new.scenarios = [self.scenarios[i] for i in rows]
        new._starts = [self._starts[i] for i in rows]
        return new

    @property
    def any_noise(self) -> bool:
        """True when some ship's scenario draws noise (its chunks need refills)."""
        return self._any_noise

    def step_arguments(self) -> tuple[Any, ...]:
        """The arguments of :func:`step_kernel` after ``action`` and ``active``, in order."""
        return self._step_args

    def row_arrays(self) -> dict[str, np.ndarray]:
        """Every per-ship array by name (a run state's copy of the batch; not copied here)."""
        return {name: getattr(self, name) for name in _ROW_ARRAYS}

    def restore(
        self,
        arrays: dict[str, np.ndarray],
        scenarios: list[Scenario | None],
        any_noise: bool,
    ) -> None:
        """Put back a state from :meth:`row_arrays` (same ``n``) and the rows' scenarios.

        ``scenarios[i]`` must be the scenario row ``i``'s parameters were set from (the next
        reset with that object keeps the row). Arrays are written in place, except the delay
        line, which is replaced when its width differs (it grows with the longest delay).
        """
        for name, value in arrays.items():
            if name not in _ROW_ARRAYS:
                raise ValueError(f"unknown batch array {name!r}")
            current = getattr(self, name)
            if name == "_delay_line" and value.shape != current.shape:
                self._delay_line = value.astype(current.dtype, copy=True)
            elif value.shape != current.shape:
                raise ValueError(f"batch array {name!r}: shape {value.shape}, not {current.shape}")
            else:
                current[...] = value
        self._bind_step_arguments()
        self._any_noise = bool(any_noise)
        self.scenarios = [None] * self.n
        self._starts = [()] * self.n
        for i, scenario in enumerate(scenarios):
            if scenario is not None:
                self._set_row_scenario(i, scenario)

    def _set_row_scenario(self, i: int, scenario: Scenario) -> None:
        # Row ``i``'s parameters are ``scenario``'s: record it and what its resets start from.
        self.scenarios[i] = scenario
        self._starts[i] = (
            *scenario.initial_state(),
            scenario.n_steps,
            scenario.delay_steps,
            bool(self.iparams[i, I_HAS_NOISE]),
        )

    def _bind_step_arguments(self) -> None:
        # The step kernel's arguments for compiled loops (``step_arguments``), built once: the
        # arrays are written in place. Replacing the delay line (widened in ``reset_row``, or by
        # ``restore``) rebuilds them; every other array is a view of the fixed buffers.
        kernel_arrays = [getattr(self, name) for name in _KERNEL_ARRAY_NAMES]
        self._step_args = (
            self.state,
            self.t,
            self.steps,
            *kernel_arrays,
            self._delay_line,
            self.delay_steps,
            self._delay_pos,
            self.applied,
            self.dt,
            self.substeps,
            self.rate_mode,
        )

    def _refill(self, i: int, rng: np.random.Generator) -> None:
        self._noise_buffer[i] = rng.standard_normal((NOISE_CHUNK, 4))
        self._noise_next[i] = 0
