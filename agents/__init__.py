"""Controllers and learned policies behind one interface, with a registry by short name.

``list_agents()`` returns the names; ``make_agent(spec, env, **params)`` builds one from an agent
spec, a registered name with optional parameters: ``"zd"``, ``"zd:gamma=50"``,
``"azg-comp:gamma=20,c=3"`` (:func:`parse_agent_spec`), ``"zd:gains=tuned"`` (the gains tuned for
the env's scenario family: :mod:`agents.tuned`). The spec string is the agent's row name in
every benchmark output. Built for a ``ShipCourseVectorEnv`` the agent acts on the whole batch
(see :mod:`agents.base`).
"""

from __future__ import annotations

import re
from collections.abc import Callable
from typing import Any

import gymnasium as gym

from .base import Agent
from .tuned import resolve_gains

_REGISTRY: dict[str, tuple[Callable[..., Agent], str]] = {}


def register_agent(name: str, factory: Callable[..., Agent], description: str = "") -> None:
    """Make ``factory(env, **params)`` available as ``make_agent(name, env, **params)``."""
    _REGISTRY[name] = (factory, description)


def list_agents() -> list[str]:
    """Registered agent names, in registration order."""
    return list(_REGISTRY)


def describe_agents() -> dict[str, str]:
    """Name to one-line description."""
    return {name: desc for name, (_, desc) in _REGISTRY.items()}


_KEY = re.compile(r"[A-Za-z_][A-Za-z0-9_]*\Z")
_INT = re.compile(r"[+-]?[0-9]+\Z")


def _spec_value(text: str) -> Any:
    # Booleans, integers and floats as Python numbers; anything else stays a string
    # (activation names such as ``sinh``, paths).
    low = text.lower()
    if low in ("true", "false"):
        return low == "true"
    if _INT.match(text):
        return int(text)
    try:
        return float(text)
    except ValueError:
        return text


def parse_agent_spec(text: str) -> tuple[str, dict[str, Any]]:
    """``"NAME[:key=value[,key=value...]]"`` -> ``(NAME, {key: value})``.

    Values become ``bool`` (``true``/``false``), ``int``, ``float`` or stay strings. A malformed
    spec (empty name, a parameter without ``=``, a repeated or non-identifier key) is a
    ``ValueError`` naming the spec; whether the name is registered is checked by ``make_agent``.
    """
    if not isinstance(text, str):
        raise ValueError(f"agent spec {text!r}: must be a string such as 'zd' or 'zd:gamma=50'")
    name, sep, rest = text.strip().partition(":")
    name = name.strip()
    if not name:
        raise ValueError(f"agent spec {text!r}: the agent name before ':' is empty")
    params: dict[str, Any] = {}
    if sep:
        if not rest.strip():
            raise ValueError(f"agent spec {text!r}: no parameters after ':' (use key=value)")
        for item in rest.split(","):
            key, eq, value = item.partition("=")
            key, value = key.strip(), value.strip()
            if not eq or not _KEY.match(key) or not value:
                raise ValueError(
                    f"agent spec {text!r}: parameter {item.strip()!r} must be key=value "
                    "(key a Python identifier, value not empty)"
                )
            if key in params:
                raise ValueError(f"agent spec {text!r}: parameter {key!r} given twice")
            params[key] = _spec_value(value)
    return name, params


def make_agent(spec: str, env: gym.Env | gym.vector.VectorEnv, **params: Any) -> Agent:
    """Build the agent of ``spec`` (``"zd"``, ``"zd:gamma=50"``) for ``env`` (single or vector).

    Keyword ``params`` are added to the spec's (a key in both is a ``ValueError``). Unknown names
    list the valid ones; bad parameter values raise the agent's own ``ValueError``.
    """
    name, spec_params = parse_agent_spec(spec)
    if name not in _REGISTRY:
        raise ValueError(f"unknown agent {name!r}; valid: {', '.join(list_agents())}")
    both = sorted(set(spec_params) & set(params))
    if both:
        raise ValueError(f"agent spec {spec!r}: {', '.join(both)} also given as keyword")
    factory, _ = _REGISTRY[name]
    # ``gains=tuned``: the gains tuned for the env's scenario family (agents/tuned.py).
    kwargs = resolve_gains(name, env, {**spec_params, **params})
    try:
        agent = factory(env, **kwargs)
    except TypeError as exc:  # an unknown keyword: say which agent and spec
        raise ValueError(f"agent spec {spec!r}: {exc}") from None
    agent.spec = spec.strip()
    return agent


# Learned policies, imported on first use so that scripted agents need no torch.
def _learned(algo: str) -> Callable[..., Agent]:
    def factory(env: gym.Env, **params: Any) -> Agent:
        from .learned import LEARNED_AGENTS

        return LEARNED_AGENTS[algo](env, **params)

    return factory


register_agent(
    "ppo", _learned("ppo"), "PPO policy (stable-baselines3) from models/; observation only"
)
register_agent(
    "sac", _learned("sac"), "SAC policy (stable-baselines3) from models/; observation only"
)


# Residual learners over ZD (they read the model from info, like ZD): loaded on first use.
def _residual(learner: str) -> Callable[..., Agent]:
    def factory(env: gym.Env, **params: Any) -> Agent:
        from .residual import RESIDUAL_AGENTS

        return RESIDUAL_AGENTS[learner](env, **params)

    return factory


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


def _register_builtin() -> None:
    # Imported here so that the registry functions exist before the agent modules load.
    from functools import partial

    from .pid import PIDAgent
    from .zero import ZeroAgent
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


_register_builtin()

__all__ = [
    "Agent",
    "describe_agents",
    "list_agents",
    "make_agent",
    "parse_agent_spec",
    "register_agent",
]
