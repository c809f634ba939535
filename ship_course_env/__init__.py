"""ShipCourse: a Gymnasium benchmark for ship course (heading) tracking.

Importing the package registers ``ShipCourse-v0`` (single env) with a native vector entry point.
"""

from __future__ import annotations

from gymnasium.envs.registration import register, registry

from .env import ShipCourseEnv
from .scenarios import Scenario, list_scenarios, make_scenario

__all__ = ["Scenario", "ShipCourseEnv", "list_scenarios", "make_scenario"]
__version__ = "0.1.0"

ENV_ID = "ShipCourse-v0"

if ENV_ID not in registry:
    # No max_episode_steps: the env truncates itself at the scenario's horizon for any dt.
    # gymnasium.make_vec(ENV_ID, num_envs=N) builds the native batched env (one compiled call
    # steps all N ships) instead of a SyncVectorEnv of N single envs.
    register(
        id=ENV_ID,
        entry_point="ship_course_env.env:ShipCourseEnv",
        vector_entry_point="ship_course_env.vector_env:ShipCourseVectorEnv",
    )
