"""The paper's reward functions (appendix "Tasks and Rewards"), exactly.

Each task reward is a named pure function of `Facts` (positions in metres, grasp flag in {0, 1}).
"""

from typing import Callable, Dict, NamedTuple, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.sim import scene

_ATANH_SQRT_095 = float(np.arctanh(np.sqrt(0.95)))


def stol(v: jax.Array, eps: float, r: float) -> jax.Array:
  """Shaped tolerance: 1 if |v| < eps, else 1 - tanh^2(atanh(sqrt(0.95)) / r * |v|)."""
  a = jnp.abs(v)
  return jnp.where(a < eps, 1.0, 1.0 - jnp.tanh(_ATANH_SQRT_095 / r * a) ** 2)


def slin(v: jax.Array, eps_min: float, eps_max: float) -> jax.Array:
  """Shaped linear: 0 below eps_min, 1 above eps_max, linear in between."""
  return jnp.clip((v - eps_min) / (eps_max - eps_min), 0.0, 1.0)


def btol(v: jax.Array, eps: float) -> jax.Array:
  """Binary tolerance: 1 if |v| < eps else 0."""
  return jnp.where(jnp.abs(v) < eps, 1.0, 0.0)


class Facts(NamedTuple):
  """What the rewards read. tcp, green, yellow: f32[3]; grasp: f32[] in {0, 1}."""
  tcp: jax.Array
  green: jax.Array
  yellow: jax.Array
  grasp: jax.Array


# Fixed MATCH_POSITIONS targets t1 (green) and t2 (yellow), resting on the basket floor.
MATCH_TARGETS = np.array([
    [scene.BASKET_CENTER[0] - 0.05, scene.BASKET_CENTER[1] + 0.05, scene.CUBE_REST_Z],
    [scene.BASKET_CENTER[0] + 0.05, scene.BASKET_CENTER[1] - 0.05, scene.CUBE_REST_Z],
], np.float32)


def _dist(a, b):
  return jnp.linalg.norm(a - b)


def reach_green(f: Facts) -> jax.Array:
  return stol(_dist(f.tcp, f.green), 0.02, 0.15)


def reach_yellow(f: Facts) -> jax.Array:
  return stol(_dist(f.tcp, f.yellow), 0.02, 0.15)


def grasp(f: Facts) -> jax.Array:
  return f.grasp


def lift_green(f: Facts) -> jax.Array:
  """Green cube's height above its resting height on the basket floor, shaped 3 -> 10 cm."""
  return slin(f.green[2] - scene.CUBE_REST_Z, 0.03, 0.10)


def _above_yellow(f: Facts) -> jax.Array:
  return _dist(f.green, f.yellow + jnp.array([0.0, 0.0, 0.05]))


def place_wide(f: Facts) -> jax.Array:
  return stol(_above_yellow(f), 0.01, 0.20)


def place_narrow(f: Facts) -> jax.Array:
  return stol(_above_yellow(f), 0.00, 0.01)


def stack(f: Facts) -> jax.Array:
  """btol(d_xy(G, Y), 0.03) * btol(d_z(G, Y) + 0.05, 0.01) * (1 - GRASP), d_z(G, Y) = z_Y - z_G."""
  d_xy = _dist(f.green[:2], f.yellow[:2])
  d_z = f.yellow[2] - f.green[2]
  return btol(d_xy, 0.03) * btol(d_z + 0.05, 0.01) * (1.0 - f.grasp)


def match_positions(f: Facts) -> jax.Array:
  return (btol(_dist(f.green, MATCH_TARGETS[0]), 0.02)
          + btol(_dist(f.yellow, MATCH_TARGETS[1]), 0.02))


REWARDS: Dict[str, Callable[[Facts], jax.Array]] = {
    "reach_green": reach_green, "grasp": grasp, "lift_green": lift_green,
    "place_wide": place_wide, "place_narrow": place_narrow, "stack": stack,
    "reach_yellow": reach_yellow, "match_positions": match_positions,
}
REWARD_MAX = {name: 1.0 for name in REWARDS}
REWARD_MAX["match_positions"] = 2.0

# Domain -> (task names, main task).
DOMAINS: Dict[str, Tuple[Tuple[str, ...], str]] = {
    "lift": (("reach_green", "grasp", "lift_green"), "lift_green"),
    "stack": (("reach_green", "grasp", "lift_green", "place_wide", "place_narrow", "stack"),
              "stack"),
    "push": (("reach_green", "reach_yellow", "match_positions"), "match_positions"),
}
