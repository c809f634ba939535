"""Controllers and learned policies behind one interface, with a registry by short name.

``list_agents()`` returns the names; ``make_agent(spec, env, **params)`` builds one from an agent
spec, a registered name with optional parameters: ``"zd"``, ``"zd:gamma=50"``,
``"azg-comp:gamma=20,c=3"`` (:func:`parse_agent_spec`), ``"zd:gains=tuned"`` (the gains tuned for
the env's scenario family: :mod:`agents.tuned`), ``"safe:ppo"`` (a wrapper: the safety filter of
:mod:`agents.safety` around any spec), ``"my_pkg.module:factory:gain=3"`` (a plugin: any
importable ``factory(env, **params)``); installed packages add agents through the entry-point
group ``shipcourse.agents``. The grammar and its checks live in :mod:`agents.specs`. The spec
string is the agent's row name in every benchmark output. Built for a ``ShipCourseVectorEnv``
the agent acts on the whole batch (see :mod:`agents.base`).
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from .base import Agent, LawAgent
from .specs import AgentSpec, parse_spec, plugin_factory, validate_spec
from .tuned import resolve_gains, tuned_agents

_REGISTRY: dict[str, tuple[Callable[..., Agent], str]] = {}
#: Wrappers (``safe:SPEC``): ``factory(env, wrapped_agent, **params)``; not agents on their own,
#: so not in :func:`list_agents`.
_WRAPPERS: dict[str, tuple[Callable[..., Agent], str]] = {}
#: Entry-point group through which installed packages add agents (``name = "pkg.mod:factory"``).
ENTRY_POINT_GROUP = "shipcourse.agents"
_entry_points_loaded = False


def register_agent(name: str, factory: Callable[..., Agent], description: str = "") -> None:
    """Make ``factory(env, **params)`` available as ``make_agent(name, env, **params)``."""
    _REGISTRY[name] = (factory, description)


def register_wrapper(name: str, factory: Callable[..., Agent], description: str = "") -> None:
    """Make ``factory(env, agent, **params)`` available as the spec ``name[:k=v]:SPEC``."""
    _WRAPPERS[name] = (factory, description)


def _load_entry_points() -> None:
    # Installed packages' agents, registered on first use under their entry-point names (a
    # name already taken by a built-in agent stays the built-in); each factory is imported only
    # when an agent of it is built or its spec is checked.
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name not in _REGISTRY and ep.name not in _WRAPPERS:
            register_agent(ep.name, _entry_point_factory(ep), f"installed plugin {ep.value}")


def _entry_point_factory(ep: Any) -> Callable[..., Agent]:
    def factory(env: gym.Env, **params: Any) -> Agent:
        return ep.load()(env, **params)

    factory.spec_target = ep.load  # type: ignore[attr-defined]
    return factory


def list_agents() -> list[str]:
    """Registered agent names, in registration order (built-in, then installed plugins)."""
    _load_entry_points()
    return list(_REGISTRY)


def describe_agents() -> dict[str, str]:
    """Name to one-line description (the agents, then the wrappers)."""
    _load_entry_points()
    return {name: desc for name, (_, desc) in (*_REGISTRY.items(), *_WRAPPERS.items())}


def parse_agent_spec(text: str) -> tuple[str, dict[str, Any]]:
    """``"NAME[:key=value[,key=value...]]"`` -> ``(NAME, {key: value})`` (:func:`.specs.parse_spec`
    gives the full :class:`.specs.AgentSpec`, wrapped specs included).

    Values become ``bool`` (``true``/``false``), ``int``, ``float`` or stay strings. A malformed
    spec is a ``ValueError`` naming the spec; :func:`check_agent_spec` checks names and keys.
    """
    spec = parse_spec(text)
    return spec.name, dict(spec.params)


def check_agent_spec(text: str) -> AgentSpec:
    """Parse ``text`` and check it against the registry (names, parameter keys) without building
    anything: a :class:`.specs.SpecError` names the field, the valid keys and the closest match."""
    _load_entry_points()
    factories = {n: f for n, (f, _) in (*_REGISTRY.items(), *_WRAPPERS.items())}
    return validate_spec(text, factories, _extra_keys)


def _extra_keys(name: str) -> tuple[str, ...]:
    # ``gains=tuned`` is resolved here (agents/tuned.py), not by the factory: offered for the
    # scripted laws, whose missing tuned gains resolve_gains explains (with the command to tune).
    factory = _REGISTRY[name][0] if name in _REGISTRY else None
    factory = getattr(factory, "func", factory)  # functools.partial
    law = isinstance(factory, type) and issubclass(factory, LawAgent)
    return ("gains",) if law or name in tuned_agents() else ()


def make_agent(spec: str, env: gym.Env | gym.vector.VectorEnv, **params: Any) -> Agent:
    """Build the agent of ``spec`` (``"zd"``, ``"zd:gamma=50"``) for ``env`` (single or vector).

    Keyword ``params`` are added to the spec's (a key in both is a ``ValueError``). Unknown names
    list the valid ones; bad parameter values raise the agent's own ``ValueError``.
    """
    parsed = check_agent_spec(spec)
    name, spec_params = parsed.name, dict(parsed.params)
    both = sorted(set(spec_params) & set(params))
    if both:
        raise ValueError(f"agent spec {spec!r}: {', '.join(both)} also given as keyword")
    if parsed.kind == "plugin":
        factory = plugin_factory(parsed)
    else:
        factory = (_WRAPPERS if parsed.kind == "wrapper" else _REGISTRY)[name][0]
    # ``gains=tuned``: the gains tuned for the env's scenario family (agents/tuned.py).
    kwargs = resolve_gains(name, env, {**spec_params, **params})
    try:
        if parsed.inner is not None:  # a wrapper: factory(env, wrapped agent, **params)
            agent = factory(env, make_agent(parsed.inner.text, env), **kwargs)
        else:
            agent = factory(env, **kwargs)
    except TypeError as exc:  # an unknown keyword of a **kwargs factory: say which spec
        raise ValueError(f"agent spec {spec!r}: {exc}") from None
    agent.spec = spec.strip()
    return agent


def _lazy(module: str, table: str, key: str) -> Callable[..., Agent]:
    # A factory that imports agents.MODULE on first use (learned agents: no torch for the
    # scripted ones); ``spec_target`` gives the specs validator the real signature.
    def target() -> Callable[..., Agent]:
        return getattr(importlib.import_module(f"agents.{module}"), table)[key]

    def factory(env: gym.Env, **params: Any) -> Agent:
        return target()(env, **params)

    factory.spec_target = target  # type: ignore[attr-defined]
    return factory


def _lazy_class(module: str, name: str) -> Callable[..., Agent]:
    # Like _lazy, for a class of agents.MODULE (the wrappers: numba compiles on first use).
    def target() -> Callable[..., Agent]:
        return getattr(importlib.import_module(f"agents.{module}"), name)

    def factory(env: gym.Env, *args: Any, **params: Any) -> Agent:
        return target()(env, *args, **params)

    factory.spec_target = target  # type: ignore[attr-defined]
    return factory


def _learned(algo: str) -> Callable[..., Agent]:
    return _lazy("learned", "LEARNED_AGENTS", algo)


def _residual(learner: str) -> Callable[..., Agent]:
    factory = _lazy("residual", "RESIDUAL_AGENTS", learner)

    def base_spec(scenario: str, path: str | None = None, **_: Any) -> str:
        # The base law's spec from the policy's metadata alone (no torch): for the benchmark's
        # plan, which runs it next to the learner (shipcourse.benchmark.plan.base_spec_for).
        from .residual import policy_base_spec

        return policy_base_spec(learner, scenario, path)

    factory.base_spec = base_spec  # type: ignore[attr-defined]
    return factory


register_agent(
    "ppo", _learned("ppo"), "PPO policy (stable-baselines3) from models/; observation only"
)
register_agent(
    "sac", _learned("sac"), "SAC policy (stable-baselines3) from models/; observation only"
)
register_agent(
    "ppo-residual",
    _residual("ppo-residual"),
    "PPO residual on ZD's commanded yaw acceleration (models/); uses the model",
)
register_agent(
    "sac-residual",
    _residual("sac-residual"),
    "SAC residual on ZD's commanded yaw acceleration (models/); uses the model",
)
register_agent(
    "ppo-gain",
    _residual("ppo-gain"),
    "PPO gain scheduling: the action picks ZD's gain each decision (models/); uses the model",
)
register_agent(
    "ppo-robust",
    _residual("ppo-robust"),
    "PPO residual over ZD trained for delay, model error, noise (frame stack); uses the model",
)
register_agent(
    "ppo-delay",
    _residual("ppo-delay"),
    "PPO residual over the delay predictor (ZD at the predicted state); uses the model",
)
register_agent(
    "ppo-tuned",
    _residual("ppo-tuned"),
    "PPO gain scheduling over the tuned ZD row (zd:gains=tuned); uses the model",
)


def _register_builtin() -> None:
    # Imported here so that the registry functions exist before the agent modules load.
    from functools import partial

    from .pid import PIDAgent
    from .zero_rudder import ZeroAgent
    from .zeroing import AdaptiveZGAgent, ZDAgent, ZGAgent

    azg = AdaptiveZGAgent
    register_agent("zd", ZDAgent, "ZD / feedback linearization, eq. (8): mu = b / phi0")
    register_agent(
        "zg", ZGAgent, "ZG controller, eq. (11): mu' = -nu phi0 f (paper gains gamma=5, nu=2)"
    )
    register_agent("azg", azg, "adaptive ZG (15)-(16), linear (17), xi = c|b'f|/(phi0^2 f^2)")
    register_agent(
        "azg-ps",
        partial(azg, activation="power-sigmoid"),
        "adaptive ZG (20) with the power-sigmoid activation (18)",
    )
    register_agent(
        "azg-sinh",
        partial(azg, activation="sinh"),
        "adaptive ZG (20) with the hyperbolic-sine activation (19)",
    )
    register_agent(
        "azg-literal",
        partial(azg, reading="literal"),
        "adaptive ZG (15) with (16) as printed: xi = (c - b'f)/(phi0^2 f^2)",
    )
    register_agent(
        "azg-comp",
        partial(azg, compensate=True),
        "adaptive ZG (15)-(16) with b' - phi0' mu in place of b' (not in the paper)",
    )
    register_agent("pid", PIDAgent, "pole-placement PID with reference feedforward (Fossen)")
    register_agent("zero", ZeroAgent, "do nothing: zero rudder at every step (the floor)")
    register_wrapper(
        "safe",
        _lazy_class("safety", "SafetyFilter"),
        "barrier-function safety filter on the yaw rate around any agent spec (safe:ppo)",
    )
    register_agent("lqg", _lazy_class("lqg", "LQGAgent"), "LQR + integral action, wave filter")
    register_agent("mpc", _lazy_class("mpc", "MPCAgent"), "MPC: rudder limits, servo, preview")
    register_agent(
        "predictor",
        _lazy_class("predictor", "PredictorAgent"),
        "ZD at the state predicted across the command delay (identified from the rudder)",
    )


_register_builtin()

__all__ = [
    "Agent",
    "AgentSpec",
    "check_agent_spec",
    "describe_agents",
    "list_agents",
    "make_agent",
    "parse_agent_spec",
    "register_agent",
    "register_wrapper",
]
