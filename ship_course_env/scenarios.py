"""Named scenarios: what the world is (plant, schedules, reference, actuator, disturbances).

A :class:`Scenario` is a frozen, validated set of parameters. :func:`make_scenario` builds a named
preset and applies keyword overrides (the same keywords ``gymnasium.make("ShipCourse-v0", ...)``
takes); every preset also exists as ``NAME-random``, which draws the parameters listed in its
``randomization`` table at each reset.

The presets, one line each, are :func:`scenarios_markdown` (the table README.md and
docs/environment.md show; a test keeps them equal).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .paths import CourseChanges, MultiSine, ReferencePath
from .reward import REWARD_RESOLUTION
from .scenario_checks import apply_overrides
from .schedules import ConstantGain, PaperSinusoid, Phi0Schedule, SlowDown
from .ships import DEG, MARINER_K, MARINER_T, SHIPS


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
    drawn = apply_overrides(scenario, overrides) if overrides else scenario
    if scenario.random_start_time > 0.0:
        # Drawn last, so the other parameters of a seed are those without a random start. Both
        # summands are range-checked options; their sum may pass start_time's own bound (1e6 s).
        start = scenario.start_time + rng.uniform(0.0, scenario.random_start_time)
        drawn = dataclasses.replace(drawn, start_time=start, random_start_time=0.0)
    return drawn


def singular_corner(scenario: str) -> dict[str, float]:
    """Overrides that pin ``scenario``'s randomized phi0 offset at the low end of its range, where
    phi0's dips come closest to zero (the paper case: 1.01, phi0 down to 1 % of its level), or
    ``{}`` where the offset is not randomized. The other parameters are drawn as usual."""
    ranges = {key: low for key, low, _ in make_scenario(scenario).randomization}
    return {"phi0_offset": ranges["phi0_offset"]} if "phi0_offset" in ranges else {}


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


def scenario_family(name: str) -> str:
    """The preset a scenario name belongs to: ``frigate-turns-random`` -> ``frigate-turns``."""
    return name.removesuffix(RANDOM_SUFFIX)


def randomized_variant(name: str) -> str:
    """The randomized variant of a scenario name (``NAME-random``; itself when it is one)."""
    return scenario_family(name) + RANDOM_SUFFIX


#: What each preset is, for the scenarios table (:func:`scenarios_markdown`): plant, reference,
#: steering gear, disturbances. ``dt`` and the horizon come from the preset itself.
SCENARIO_TABLE = {
    "paper": (
        "Sec. IV: `phi1 = phi2 = 100`, `phi0 = 1000 (sin(t-3) + 1.01)` (dips to 10 six times)",
        "`sin(0.2 pi t)`",
        "none, +-50 rad",
        "none",
    ),
    "frigate-turns": (
        "Norrbin frigate (Van Amerongen 1982) at 9 m/s: `K = 0.18`, `T = 27 s`, `n3 = 0.6` "
        "(table 6-12 m/s, `speed=` override)",
        "four course changes (+20, -20, +10, 0 deg) through `w^3/(s+w)^3`, `w = 0.1`",
        "30 deg, 5 deg/s, 1 s servo",
        "none",
    ),
    "frigate-waves": (
        "same",
        "same",
        "same",
        "Fossen wave filter (`w0 = 0.8`, `lambda = 0.1`), Gauss-Markov wind bias, heading and "
        "yaw-rate sensor noise",
    ),
    "mariner-slowdown": (
        "Mariner (`K = 0.185`, `T = 107.3 s` at 7.7 m/s), Nomoto-scaled `phi0 ~ U^2` as it slows "
        "to 0.77 m/s between 60 and 360 s: `phi0` falls 100-fold",
        "course changes (+15, 0, +5 deg), `w = 0.05`",
        "35 deg, 2.3 deg/s (SOLAS), 1 s servo",
        "wind bias",
    ),
}


def _duration(seconds: float) -> str:
    return f"{seconds * 1000:g} ms" if seconds < 0.01 else f"{seconds:g} s"


def scenarios_markdown() -> str:
    """The Markdown table of the presets (README.md and docs/environment.md show it)."""
    lines = [
        "| name | plant | reference | steering gear | disturbances | dt / horizon |",
        "|---|---|---|---|---|---|",
    ]
    for name in PRESETS:
        sc = PRESETS[name]()
        label = f"`{name}`" + (" (default)" if name == "paper" else "")
        timing = f"{_duration(sc.dt)} / {_duration(sc.horizon)}"
        lines.append(f"| {label} | " + " | ".join((*SCENARIO_TABLE[name], timing)) + " |")
    return "\n".join(lines)


def list_scenarios() -> list[str]:
    """Names of every preset and its randomized variant (``NAME-random``)."""
    return [n for base in PRESETS for n in (base, randomized_variant(base))]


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
    if scenario_family(name) not in PRESETS:
        raise ValueError(f"unknown scenario {name!r}; valid: {', '.join(list_scenarios())}")
    randomized = name.endswith(RANDOM_SUFFIX)
    base = PRESETS[scenario_family(name)]()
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
