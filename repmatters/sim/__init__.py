"""Simulation: the MJX Sawyer basket cell, its tasks, controller and scripted experts."""

from repmatters import cpu_flags as _cpu_flags  # noqa: F401
from repmatters.sim import rewards, scene, wrappers
from repmatters.sim.env import SawyerBasketEnv, default_config, make_env, resolve_impl
from repmatters.sim.types import State
from repmatters.sim.wrappers import BatchEnv

TASK_DOMAINS = tuple(sorted(rewards.DOMAINS))
