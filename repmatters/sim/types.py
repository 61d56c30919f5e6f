"""The env State pytree (MuJoCo Playground style)."""

from typing import Any, Dict

import jax
from flax import struct


@struct.dataclass
class State:
  """One env's state; every field is a pytree leaf or dict of leaves (vmap adds a batch axis).

  data:    mjx.Data of the simulator.
  obs:     {'proprio': f32[P], 'features': f32[F], optional 'images': u8[C, H, W, 3]}.
  reward:  f32[] main-task reward.
  rewards: f32[T] reward of every task of the domain (order of env.task_names).
  done:    f32[] 1.0 when the episode ended at this step (time limit or NaN physics).
  metrics: dict of f32[] scalars (reward terms, counters).
  info:    dict of extra state (step count, rng, success, histories...).
  """
  data: Any
  obs: Dict[str, jax.Array]
  reward: jax.Array
  rewards: jax.Array
  done: jax.Array
  metrics: Dict[str, jax.Array]
  info: Dict[str, Any]
