"""Named scenarios: what the world is (plant, schedules, reference, actuator, disturbances).

A :class:`Scenario` is a frozen, validated set of parameters. :func:`make_scenario` builds a named
preset and applies keyword overrides (the same keywords ``gymnasium.make("ShipCourse-v0", ...)``
takes); every preset also exists as ``NAME-random``, which draws the parameters listed in its
``randomization`` table at each reset.

| name            | plant                                   | reference                      | actuator              | disturbance              |
|-----------------|-----------------------------------------|--------------------------------|-----------------------|--------------------------|
| ``paper``       | paper Sec. IV: phi1 = phi2 = 100, phi0 = 1000 (sin(t-3)+1.01) | ``sin(0.2 pi t)``, 40 s | none (+-50 rad)   | none                     |
| ``frigate-turns`` | Norrbin frigate at 9 m/s (Van Amerongen) | four course changes, 400 s | 30 deg, 5 deg/s, 1 s servo | none             |
| ``frigate-waves`` | same                                  | same                           | same                  | waves, wind, sensor noise |
| ``mariner-slowdown`` | Mariner, Nomoto-scaled, 7.7 -> 0.77 m/s (phi0 / 100) | course changes, 600 s | 35 deg, 2.3 deg/s, 1 s servo | wind     |
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .paths import CourseChanges, MultiSine, ReferencePath
from .reward import REWARD_RESOLUTION
from .schedules import ConstantGain, PaperSinusoid, Phi0Schedule, SlowDown

DEG = math.pi / 180.0


@dataclass(frozen=True)
class ShipModel:
    """Speed-dependent Norrbin parameters ``T r' + n3 r^3 + r = K delta``, linear in speed."""

    name: str
    speeds: tuple[float, ...]
    gains: tuple[float, ...]
    time_constants: tuple[float, ...]
    n3: tuple[float, ...]

    def at_speed(self, speed: float) -> tuple[float, float, float]:
        """``(phi0, phi1, phi2) = (K/T, -1/T, -n3/T)`` at ``speed`` (m/s), linear interpolation."""
        lo, hi = self.speeds[0], self.speeds[-1]
        if not lo <= speed <= hi:
            raise ValueError(f"speed={speed!r}: the {self.name} data cover {lo} to {hi} m/s")
        gain = float(np.interp(speed, self.speeds, self.gains))
        tconst = float(np.interp(speed, self.speeds, self.time_constants))
        n3 = float(np.interp(speed, self.speeds, self.n3))
        return gain / tconst, -1.0 / tconst, -n3 / tconst


# Van Amerongen (1982) via Fossen's MSS toolbox; valid 5 to 12 m/s (we use 6 to 12, the table).
FRIGATE = ShipModel(
    "Norrbin frigate", (6.0, 9.0, 12.0), (0.08, 0.18, 0.23), (20.0, 27.0, 21.0), (0.4, 0.6, 0.3)
)
# Mariner-class cargo ship, first-order Nomoto (no cubic term in the public data).
MARINER_K, MARINER_T, MARINER_SPEED = 0.185, 107.3, 7.7175

SHIPS = {"frigate": FRIGATE}


@dataclass(frozen=True)
class Scenario:
    """All parameters of one episode's world. Angles in rad, times in s."""

    name: str = "paper"
    description: str = ""
    dt: float = 0.001
    horizon: float = 40.0
    substeps: int = 10
    max_substep: float = 1e-4
    phi0_schedule: Phi0Schedule = field(default_factory=PaperSinusoid)
    phi1: float = 100.0
    phi2: float = 100.0
    ship: str = ""
    speed: float = 0.0
    reference: ReferencePath = field(default_factory=MultiSine)
    ref_amplitude_scale: float = 1.0
    ref_frequency_scale: float = 1.0
    initial_yaw: float = 0.0
    initial_yaw_rate: float = 0.0
    # Training curricula: an episode may start ``start_time`` seconds into the phi0 schedule and
    # the reference (``random_start_time > 0``: drawn per episode in ``start_time + [0, that]``),
    # and with ``start_on_reference`` the initial yaw and yaw rate are offsets from the
    # reference's at the start. The episode's own clock (``info["t"]``) still starts at 0.
    start_time: float = 0.0
    random_start_time: float = 0.0
    start_on_reference: bool = False
    rudder_max: float = 50.0
    rudder_rate_max: float = math.inf
    servo_time_constant: float = 0.0
    rate_action_scale: float = 200.0
    action_mode: str = "angle"
    wave_std: float = 0.0
    wave_omega: float = 0.8
    wave_damping: float = 0.1
    wind_std: float = 0.0
    wind_time_constant: float = 100.0
    yaw_noise_std: float = 0.0
    yaw_rate_noise_std: float = 0.0
    action_delay: float = 0.0
    crash_yaw_rate: float = 10.0
    reward_sigma: float = REWARD_RESOLUTION  # 1e-4 rad: the paper case's heading scale is 1 rad
    rudder_penalty: float = 0.1
    survival_bonus: float = 0.1
    heading_scale: float = 1.0
    model_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    model_error_random: bool = False
    randomize: bool = False
    randomization: tuple[tuple[str, float, float], ...] = ()

    # -- derived quantities -------------------------------------------------------------------
    @property
    def delay_steps(self) -> int:
        """Control steps between a command and the step it takes effect (``action_delay / dt``)."""
        return round(self.action_delay / self.dt)

    @property
    def n_steps(self) -> int:
        """Control steps per episode: the horizon is reached for any ``dt``."""
        return max(1, math.ceil(self.horizon / self.dt - 1e-9))

    def path(self) -> ReferencePath:
        """The reference with the amplitude and frequency scales applied."""
        return self._scaled_path().shifted(self.start_time)

    def _scaled_path(self) -> ReferencePath:
        ref, a, f = self.reference, self.ref_amplitude_scale, self.ref_frequency_scale
        if a == 1.0 and f == 1.0:
            return ref
        if isinstance(ref, MultiSine):
            return dataclasses.replace(
                ref,
                amplitudes=tuple(a * x for x in ref.amplitudes),
                omegas=tuple(f * x for x in ref.omegas),
                bias=a * ref.bias,
            )
        assert isinstance(ref, CourseChanges)
        return dataclasses.replace(
            ref,
            headings=tuple(a * x for x in ref.headings),
            initial=a * ref.initial,
            omega=f * ref.omega,
        )

    def plant(self) -> tuple[Phi0Schedule, float, float]:
        """Nominal ``(phi0 schedule, phi1, phi2)``; a ``ship`` at ``speed`` overrides the constants."""
        if self.ship:
            phi0, phi1, phi2 = SHIPS[self.ship].at_speed(self.speed)
            schedule = self.phi0_schedule
            if isinstance(schedule, ConstantGain):
                schedule = ConstantGain(phi0)
            return schedule.shifted(self.start_time), phi1, phi2
        return self.phi0_schedule.shifted(self.start_time), self.phi1, self.phi2

    def initial_state(self) -> tuple[float, float]:
        """Initial ``(yaw, yaw rate)``: ``initial_yaw``, ``initial_yaw_rate``, plus the
        reference's heading and rate at the start when ``start_on_reference``."""
        if not self.start_on_reference:
            return self.initial_yaw, self.initial_yaw_rate
        y, y1, _, _ = self.path()(0.0)
        return y + self.initial_yaw, y1 + self.initial_yaw_rate

    def scales(self) -> tuple[float, float, float]:
        """Observation scales for heading, rate and acceleration (from the reference)."""
        h, r, acc = self.path().scales()
        # The floor keeps r and acc nonzero for a subnormal heading_scale on a zero reference
        # (1e-3 * 5e-324 underflows to 0, and the compiled measure would divide by it).
        h = max(h, self.heading_scale, 1e-9)
        return h, max(r, 1e-3 * h), max(acc, 1e-4 * h)


# ---- validation -----------------------------------------------------------------------------
INF = math.inf
# field: (low, high, low_open, description); numbers are inclusive unless low_open.
RANGES: dict[str, tuple[float, float, bool]] = {
    "dt": (0.0, 10.0, True),
    "horizon": (0.0, 1e6, True),
    "substeps": (1, 100_000, False),
    "max_substep": (0.0, 10.0, True),
    "phi1": (-1e4, 1e4, False),
    "phi2": (-1e4, 1e4, False),
    "speed": (0.0, 100.0, False),
    "ref_amplitude_scale": (0.0, 100.0, False),
    "ref_frequency_scale": (1e-6, 100.0, False),  # far below: the scaled omega underflows
    "initial_yaw": (-100.0, 100.0, False),
    "initial_yaw_rate": (-10.0, 10.0, False),
    "start_time": (0.0, 1e6, False),
    "random_start_time": (0.0, 1e6, False),
    "rudder_max": (0.0, 1e4, True),
    "rudder_rate_max": (0.0, INF, True),
    "servo_time_constant": (0.0, 1e3, False),
    "rate_action_scale": (0.0, 1e8, True),
    "wave_std": (0.0, 1e3, False),
    "wave_omega": (0.0, 100.0, True),
    "wave_damping": (0.0, 10.0, True),
    "wind_std": (0.0, 1e3, False),
    "wind_time_constant": (0.0, 1e6, True),
    "yaw_noise_std": (0.0, 10.0, False),
    "yaw_rate_noise_std": (0.0, 10.0, False),
    "action_delay": (0.0, 1e3, False),
    "crash_yaw_rate": (0.0, 1e4, True),
    "reward_sigma": (0.0, 1e3, True),
    "rudder_penalty": (0.0, 0.5, False),
    "survival_bonus": (0.0, 1.0, False),
    "heading_scale": (0.0, 1e3, True),
}
ACTION_MODES = ("angle", "rate")
MAX_EPISODE_STEPS = 10_000_000
MODEL_ERROR_LIMIT = 0.9
#: Longest command delay in control steps (the delay line holds one float per step and ship).
MAX_DELAY_STEPS = 100_000


# Schedule and path parameters (``phi0_<field>``, ``ref_<field>``, each entry of a tuple field):
# bounds that keep phi0, y_d and their derivatives finite in float64 (with the scales above, the
# largest products such as ``level * omega`` or ``A w^3`` stay below about 1e16).
SCHEDULE_RANGES: dict[str, tuple[float, float, bool]] = {
    "level": (0.0, 1e6, True),
    "omega": (0.0, 100.0, False),
    "phase": (-1e3, 1e3, False),
    "offset": (-100.0, 100.0, False),
    "value": (-1e6, 1e6, False),
    "speed_ratio": (0.0, 1.0, True),
    "t_start": (0.0, 1e6, False),
    "duration": (0.0, 1e6, True),
}
REFERENCE_RANGES: dict[str, tuple[float, float, bool]] = {
    "amplitudes": (-100.0, 100.0, False),
    "omegas": (0.0, 100.0, False),
    "phases": (-1e3, 1e3, False),
    "bias": (-100.0, 100.0, False),
    "times": (0.0, 1e6, False),
    "headings": (-100.0, 100.0, False),
    "omega": (1e-6, 100.0, False),
    "initial": (-100.0, 100.0, False),
}


def _scalar(value: Any) -> Any:
    """A 0-d numeric numpy array as the number it holds (``np.float64(x)`` and ``np.array(x)``
    are accepted wherever a number is); anything else unchanged."""
    if isinstance(value, np.ndarray) and value.ndim == 0 and value.dtype.kind in "iuf":
        return value.item()
    return value


def _check_number(name: str, value: Any, bounds: tuple[float, float, bool] | None = None) -> float:
    value = _scalar(value)
    low, high, low_open = RANGES[name] if bounds is None else bounds
    integer = name == "substeps"
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        kind = "an integer" if integer else "a number"
        raise ValueError(f"{name}={value!r}: must be {kind} in {_range_text(name, bounds)}")
    if integer and not (math.isfinite(value) and int(value) == value):
        raise ValueError(f"{name}={value!r}: must be an integer in {_range_text(name, bounds)}")
    v = int(value) if integer else float(value)
    if (
        math.isnan(v)
        or v > high
        or v < low
        or (low_open and v == low)
        or (math.isinf(v) and not math.isinf(high))
    ):
        raise ValueError(f"{name}={value!r}: allowed range is {_range_text(name, bounds)}")
    return v


def _range_text(name: str, bounds: tuple[float, float, bool] | None = None) -> str:
    low, high, low_open = RANGES[name] if bounds is None else bounds
    return f"{'(' if low_open else '['}{low}, {high}]"


def _check_field(key: str, field_name: str, value: Any, default: Any, table: dict) -> Any:
    """Validate a ``phi0_*`` or ``ref_*`` override: a number, or a sequence of numbers for a tuple
    field, each inside ``table[field_name]`` (any finite number if the field has no entry)."""
    bounds = table.get(field_name, (-math.inf, math.inf, False))
    if isinstance(default, tuple):
        try:
            flat = not isinstance(value, (str, bytes)) and np.ndim(value) == 1
        except ValueError:  # ragged nested lists
            flat = False
        if not (flat and isinstance(value, (tuple, list, np.ndarray))):
            raise ValueError(
                f"{key}={value!r}: must be a flat sequence of numbers, each in "
                f"{_range_text(key, bounds)}"
            )
        try:
            return tuple(_check_number(key, item, bounds) for item in value)
        except ValueError:
            raise ValueError(
                f"{key}={value!r}: every entry must be a number in {_range_text(key, bounds)}"
            ) from None
    v = _check_number(key, value, bounds)
    if math.isinf(v):
        raise ValueError(f"{key}={value!r}: must be a finite number")
    return v


def _model_error(value: Any) -> tuple[float, float, float]:
    allowed = (
        f"must be a number or three numbers (phi0, phi1, phi2), "
        f"each in [-{MODEL_ERROR_LIMIT}, {MODEL_ERROR_LIMIT}]"
    )
    numeric = (int, float, np.integer, np.floating)
    value = _scalar(value)
    if isinstance(value, numeric) and not isinstance(value, bool):
        items: tuple[Any, ...] = (value,) * 3
    elif isinstance(value, (tuple, list, np.ndarray)) and np.ndim(value) == 1 and len(value) == 3:
        items = tuple(value)
    else:
        raise ValueError(f"model_error={value!r}: {allowed}")
    if any(isinstance(v, bool) or not isinstance(v, numeric) for v in items):
        raise ValueError(f"model_error={value!r}: {allowed}")
    values = tuple(float(v) for v in items)
    for v in values:
        if not -MODEL_ERROR_LIMIT <= v <= MODEL_ERROR_LIMIT:  # also rejects NaN
            raise ValueError(
                f"model_error={value!r}: relative errors must lie in "
                f"[-{MODEL_ERROR_LIMIT}, {MODEL_ERROR_LIMIT}]"
            )
    return values  # type: ignore[return-value]


def override_names(scenario: Scenario) -> list[str]:
    """Every keyword ``make_scenario`` accepts for this scenario."""
    names = [*RANGES, "action_mode", "model_error", "model_error_random", "randomize"]
    names += ["start_on_reference"]
    names += [f"phi0_{f.name}" for f in dataclasses.fields(scenario.phi0_schedule)]
    names += [f"ref_{f.name}" for f in dataclasses.fields(scenario.reference)]
    return sorted(names)


def apply_overrides(scenario: Scenario, overrides: dict[str, Any]) -> Scenario:
    """Return ``scenario`` with validated overrides; unknown keys raise ``ValueError``."""
    changes: dict[str, Any] = {}
    schedule_changes: dict[str, Any] = {}
    reference_changes: dict[str, Any] = {}
    schedule_fields = {f.name for f in dataclasses.fields(scenario.phi0_schedule)}
    reference_fields = {f.name for f in dataclasses.fields(scenario.reference)}
    for key, value in overrides.items():
        if key in RANGES:
            changes[key] = _check_number(key, value)
        elif key == "action_mode":
            if value not in ACTION_MODES:
                raise ValueError(f"action_mode={value!r}: must be one of {ACTION_MODES}")
            changes[key] = value
        elif key == "model_error":
            changes[key] = _model_error(value)
        elif key in ("model_error_random", "randomize", "start_on_reference"):
            if not isinstance(value, (bool, np.bool_)):
                raise ValueError(f"{key}={value!r}: must be True or False")
            changes[key] = bool(value)
        elif key.startswith("phi0_") and key[5:] in schedule_fields:
            default = getattr(scenario.phi0_schedule, key[5:])
            schedule_changes[key[5:]] = _check_field(key, key[5:], value, default, SCHEDULE_RANGES)
        elif key.startswith("ref_") and key[4:] in reference_fields:
            default = getattr(scenario.reference, key[4:])
            reference_changes[key[4:]] = _check_field(
                key, key[4:], value, default, REFERENCE_RANGES
            )
        else:
            raise ValueError(
                f"unknown parameter {key!r} for scenario {scenario.name!r}; allowed: "
                + ", ".join(override_names(scenario))
            )
    if schedule_changes:
        changes["phi0_schedule"] = dataclasses.replace(scenario.phi0_schedule, **schedule_changes)
    if reference_changes:
        try:
            changes["reference"] = dataclasses.replace(scenario.reference, **reference_changes)
        except (TypeError, ValueError) as exc:
            given = ", ".join(f"ref_{k}={v!r}" for k, v in reference_changes.items())
            raise ValueError(f"reference override {given}: {exc}") from None
    _check_not_ignored(scenario, overrides)
    if ("dt" in changes or "max_substep" in changes) and "substeps" not in changes:
        # Keep the internal step (and so the accuracy) when only dt changes.
        dt = changes.get("dt", scenario.dt)
        max_substep = changes.get("max_substep", scenario.max_substep)
        ratio = dt / max_substep  # may be inf for a tiny max_substep: check before ceil
        most = RANGES["substeps"][1]
        if not ratio <= most:
            raise ValueError(
                f"max_substep={max_substep!r} with dt={dt!r} needs {ratio:.3g} RK4 substeps per "
                f"step; at most {most} allowed (raise max_substep or set substeps)"
            )
        changes["substeps"] = max(1, math.ceil(ratio - 1e-9))
    result = dataclasses.replace(scenario, **changes)
    _check_consistency(result)
    return result


def _check_not_ignored(scenario: Scenario, overrides: dict[str, Any]) -> None:
    # A ship model sets phi0, phi1 and phi2 from its speed (see Scenario.plant), so these
    # overrides would be silently ignored there; and speed means nothing without a ship model.
    if scenario.ship:
        for key in ("phi1", "phi2", "phi0_value"):
            if key in overrides:
                raise ValueError(
                    f"{key}: on scenario {scenario.name!r} the {SHIPS[scenario.ship].name} data "
                    "set phi0, phi1 and phi2 from the speed; override speed (or model_error) "
                    "instead"
                )
    elif "speed" in overrides:
        raise ValueError(
            f"speed: scenario {scenario.name!r} has no ship model (speed applies to "
            + ", ".join(n for n in PRESETS if PRESETS[n]().ship)
            + "); override phi0_*, phi1 and phi2 instead"
        )


def _check_consistency(s: Scenario) -> None:
    try:  # the scales multiply the path's parameters: a tiny frequency scale underflows omega
        s.path()
    except ValueError as exc:
        raise ValueError(
            f"ref_frequency_scale={s.ref_frequency_scale!r}, ref_amplitude_scale="
            f"{s.ref_amplitude_scale!r}: the scaled reference is invalid ({exc})"
        ) from None
    if s.rudder_penalty > s.survival_bonus:
        # Then a surviving step could earn less than the crash step's 0 and crashing would pay.
        raise ValueError(
            f"rudder_penalty={s.rudder_penalty} > survival_bonus={s.survival_bonus}: a surviving "
            "step could earn less than a crash (reward 0), so crashing would pay; need "
            "rudder_penalty <= survival_bonus"
        )
    if s.ship:
        s.plant()  # raises if the speed is outside the ship's data
    sched = s.phi0_schedule
    if isinstance(sched, SlowDown):
        if not 0.0 < sched.speed_ratio <= 1.0:
            raise ValueError(f"phi0_speed_ratio={sched.speed_ratio}: allowed range is (0, 1]")
        if sched.duration <= 0.0:
            raise ValueError(f"phi0_duration={sched.duration}: must be > 0")
    if s.action_mode == "rate" and not math.isfinite(s.rate_action_scale):
        raise ValueError("rate_action_scale must be finite in rate mode")
    steps = s.action_delay / s.dt
    if abs(steps - round(steps)) > 1e-9 * max(1.0, steps):
        raise ValueError(
            f"action_delay={s.action_delay!r}: must be a whole number of control steps "
            f"(a multiple of dt={s.dt!r}: 0, {s.dt!r}, {2 * s.dt!r}, ...)"
        )
    if round(steps) > MAX_DELAY_STEPS:
        raise ValueError(
            f"action_delay={s.action_delay!r}: at most {MAX_DELAY_STEPS} control steps of "
            f"dt={s.dt!r} allowed"
        )
    # horizon / dt overflows to inf for a subnormal dt: compare before rounding it to an int.
    steps = s.horizon / s.dt
    if not steps <= MAX_EPISODE_STEPS:
        raise ValueError(
            f"dt={s.dt!r} with horizon={s.horizon!r}: {steps:.3g} steps per episode; at most "
            f"{MAX_EPISODE_STEPS:.0e} allowed (raise dt or shorten the horizon)"
        )
    if s.dt > s.horizon:
        raise ValueError(
            f"dt={s.dt!r} > horizon={s.horizon!r}: an episode must hold at least one whole "
            "step; allowed: dt <= horizon"
        )


def sample(scenario: Scenario, rng: np.random.Generator) -> Scenario:
    """Draw the randomized parameters (uniform in their ranges) and the per-episode model error."""
    overrides: dict[str, Any] = {}
    if scenario.randomize:
        for key, low, high in scenario.randomization:
            value = rng.uniform(low, high)
            overrides[key] = value
    if scenario.model_error_random:
        bound = np.abs(np.asarray(scenario.model_error))
        overrides["model_error"] = tuple(rng.uniform(-bound, bound))
        overrides["model_error_random"] = True
    if scenario.random_start_time > 0.0:
        # Drawn last, so the other parameters of a seed are those without a random start.
        overrides["start_time"] = scenario.start_time + rng.uniform(0.0, scenario.random_start_time)
        overrides["random_start_time"] = 0.0
    if not overrides:
        return scenario
    return apply_overrides(scenario, overrides)


# ---- presets --------------------------------------------------------------------------------
def _paper() -> Scenario:
    return Scenario(
        name="paper",
        description="Fu et al. (2019) Sec. IV: phi1 = phi2 = 100, phi0 = 1000 (sin(t - 3) + 1.01), "
        "y_d = sin(0.2 pi t), 40 s, zero initial state",
        randomization=(
            ("phi0_phase", 0.0, 2.0 * math.pi),
            ("phi0_level", 800.0, 1200.0),
            ("phi0_offset", 1.01, 1.5),
            ("ref_amplitude_scale", 0.5, 1.5),
            ("ref_frequency_scale", 0.5, 1.5),
            ("initial_yaw", -0.1, 0.1),
            ("initial_yaw_rate", -0.05, 0.05),
        ),
    )


_FRIGATE_TURNS = CourseChanges(
    times=(10.0, 110.0, 210.0, 310.0), headings=(20 * DEG, -20 * DEG, 10 * DEG, 0.0), omega=0.1
)
_SHIP_RANDOM = (
    ("speed", 6.0, 12.0),
    ("ref_amplitude_scale", 0.5, 1.5),
    ("ref_frequency_scale", 0.5, 2.0),
    ("initial_yaw", -5 * DEG, 5 * DEG),
    ("initial_yaw_rate", -0.002, 0.002),
)


def _frigate_turns() -> Scenario:
    return Scenario(
        name="frigate-turns",
        description="Norrbin frigate (Van Amerongen 1982) at 9 m/s, four course changes of up to "
        "40 deg, rudder 30 deg / 5 deg/s with a 1 s servo",
        dt=0.1,
        horizon=400.0,
        substeps=5,
        max_substep=0.02,
        phi0_schedule=ConstantGain(1.0),
        ship="frigate",
        speed=9.0,
        phi1=0.0,
        phi2=0.0,
        reference=_FRIGATE_TURNS,
        rudder_max=30 * DEG,
        rudder_rate_max=5 * DEG,
        servo_time_constant=1.0,
        rate_action_scale=5 * DEG,
        crash_yaw_rate=1.0,
        reward_sigma=REWARD_RESOLUTION * 20 * DEG,  # the heading scale times the resolution
        heading_scale=20 * DEG,
        randomization=_SHIP_RANDOM,
    )


def _frigate_waves() -> Scenario:
    return dataclasses.replace(
        _frigate_turns(),
        name="frigate-waves",
        description="frigate-turns with Fossen's wave filter (w0 = 0.8 rad/s, lambda = 0.1), a "
        "Gauss-Markov wind bias and heading/yaw-rate sensor noise",
        wave_std=3e-4,
        wind_std=3e-4,
        wind_time_constant=100.0,
        yaw_noise_std=0.2 * DEG,
        yaw_rate_noise_std=0.02 * DEG,
        randomization=(*_SHIP_RANDOM, ("wave_std", 0.0001, 0.0005), ("wind_std", 0.0001, 0.0005)),
    )


def _mariner_slowdown() -> Scenario:
    phi0 = MARINER_K / MARINER_T
    return Scenario(
        name="mariner-slowdown",
        description="Mariner cargo ship (K = 0.185, T = 107.3 s at 7.7 m/s) slowing to a tenth of "
        "its speed between 60 and 360 s: Nomoto scaling makes phi0 ~ U^2 fall 100-fold",
        dt=0.1,
        horizon=600.0,
        substeps=5,
        max_substep=0.02,
        phi0_schedule=SlowDown(value=phi0, speed_ratio=0.1, t_start=60.0, duration=300.0),
        phi1=-1.0 / MARINER_T,
        phi2=0.0,
        reference=CourseChanges(
            times=(20.0, 200.0, 420.0), headings=(15 * DEG, 0.0, 5 * DEG), omega=0.05
        ),
        rudder_max=35 * DEG,
        rudder_rate_max=2.3 * DEG,
        servo_time_constant=1.0,
        rate_action_scale=2.3 * DEG,
        wind_std=2e-6,
        wind_time_constant=100.0,
        crash_yaw_rate=1.0,
        reward_sigma=REWARD_RESOLUTION * 15 * DEG,  # the heading scale times the resolution
        heading_scale=15 * DEG,
        randomization=(
            ("phi0_speed_ratio", 0.08, 0.2),
            ("phi0_t_start", 30.0, 120.0),
            ("ref_amplitude_scale", 0.5, 1.5),
            ("ref_frequency_scale", 0.5, 2.0),
            ("initial_yaw", -5 * DEG, 5 * DEG),
        ),
    )


PRESETS = {
    "paper": _paper,
    "frigate-turns": _frigate_turns,
    "frigate-waves": _frigate_waves,
    "mariner-slowdown": _mariner_slowdown,
}
RANDOM_SUFFIX = "-random"


def list_scenarios() -> list[str]:
    """Names of every preset and its randomized variant (``NAME-random``)."""
    return [n for base in PRESETS for n in (base, base + RANDOM_SUFFIX)]


def make_scenario(name: str = "paper", **overrides: Any) -> Scenario:
    """Build the preset ``name`` (or ``NAME-random``) with keyword overrides applied.

    On a randomized variant, an overridden parameter is fixed at the given value in every episode
    (it is removed from the ``randomization`` table); the others are still drawn.
    """
    if not isinstance(name, str):
        raise ValueError(
            f"unknown scenario {name!r}: must be one scenario name (a string); a vector env runs one "
            "scenario on all its ships, so make one env per scenario; valid: "
            + ", ".join(list_scenarios())
        )
    if name.removesuffix(RANDOM_SUFFIX) not in PRESETS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(list_scenarios())}")
    randomized = name.endswith(RANDOM_SUFFIX)
    base = PRESETS[name.removesuffix(RANDOM_SUFFIX)]()
    # A parameter the caller sets explicitly is fixed: it leaves the randomization table, so
    # ``paper-random`` with ``phi0_offset=1.5`` keeps 1.5 in every episode (the rest is drawn).
    table = tuple(row for row in base.randomization if row[0] not in overrides)
    base = dataclasses.replace(base, randomization=table)
    if randomized:
        base = dataclasses.replace(base, name=name, randomize=True)
    return apply_overrides(base, overrides)


#: Keys of ``reset(options=...)`` (single and vector env): per-episode overrides.
RESET_OPTION_KEYS = (
    "initial_yaw",
    "initial_yaw_rate",
    "model_error",
    "action_delay",
    "yaw_noise_std",
    "yaw_rate_noise_std",
)


def check_reset_options(options: dict[str, Any], extra: tuple[str, ...] = ()) -> None:
    """Raise ``ValueError`` naming unknown reset options and the allowed ones."""
    allowed = (*RESET_OPTION_KEYS, *extra)
    unknown = set(options) - set(allowed)
    if unknown:
        raise ValueError(f"unknown reset option(s) {sorted(unknown)}; allowed: {list(allowed)}")


def episode_scenario(
    scenario: Scenario, rng: np.random.Generator, options: dict[str, Any] | None
) -> Scenario:
    """The scenario of one episode: drawn from ``scenario`` (its ``-random`` ranges) with ``rng``,
    then the reset options applied (validated like ``make`` overrides)."""
    episode = sample(scenario, rng)
    if options:
        check_reset_options(options)
        episode = apply_overrides(episode, dict(options))
    return episode
