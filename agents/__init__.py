"""Controllers and learned policies behind one interface, with a registry by short name.

``list_agents()`` returns the names; ``make_agent(name, env, **params)`` builds one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import gymnasium as gym

from .base import Agent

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


def make_agent(name: str, env: gym.Env, **params: Any) -> Agent:
    """Build the agent registered as ``name`` for ``env``; unknown names list the valid ones."""
    if name not in _REGISTRY:
        raise ValueError(f"unknown agent {name!r}; valid: {', '.join(list_agents())}")
    factory, _ = _REGISTRY[name]
    return factory(env, **params)


__all__ = ["Agent", "describe_agents", "list_agents", "make_agent", "register_agent"]
