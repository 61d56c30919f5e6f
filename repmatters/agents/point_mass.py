"""A tiny pure-JAX multi-task env with the `repmatters.sim` State interface.

A point in [-1, 1]^2 moves by 0.1 * clip(action) per step toward a random target. Tasks:
`near` (shaped: 1 - tanh(2 d)), `right` (shaped: (x + 1) / 2, a distractor) and `reach` (main,
sparse: 1 when d < 0.1). Used by the CPU tests and for smoke runs of the training binary
(`--task=point_mass`); `image_size > 0` adds obs['images'] u8[1, S, S, 3] (agent in red, target
in green) for the pixel path.
"""

from typing import Tuple

import jax
import jax.numpy as jnp

from repmatters.sim.types import State

SUCCESS_RADIUS = 0.1


class PointMass:
  """Single-env, pure, jit/vmap-able."""

  task_names: Tuple[str, ...] = ("near", "right", "reach")
  main_task = "reach"
  action_size = 2

  def __init__(self, episode_length: int = 40, image_size: int = 0):
    self.episode_length = episode_length
    self.image_size = image_size

  def _obs(self, pos: jax.Array, target: jax.Array, step: jax.Array):
    time_left = 1.0 - step.astype(jnp.float32) / self.episode_length
    obs = {
        "features": jnp.concatenate([pos, target, target - pos, time_left[None]]),
        "proprio": pos,
    }
    if self.image_size:
      grid = (jnp.arange(self.image_size, dtype=jnp.float32) + 0.5) / self.image_size * 2 - 1
      yy, xx = jnp.meshgrid(grid, grid, indexing="ij")

      def blob(p):
        return jnp.exp(-((xx - p[0])**2 + (yy - p[1])**2) / 0.02)

      image = jnp.stack([blob(pos), blob(target), jnp.zeros_like(xx)], axis=-1)
      obs["images"] = (image * 255).astype(jnp.uint8)[None]
    return obs

  def _rewards(self, pos: jax.Array, target: jax.Array) -> jax.Array:
    dist = jnp.linalg.norm(pos - target)
    return jnp.stack([1.0 - jnp.tanh(2.0 * dist), (pos[0] + 1.0) / 2.0,
                      (dist < SUCCESS_RADIUS).astype(jnp.float32)])

  def reset(self, key: jax.Array) -> State:
    pos_key, target_key = jax.random.split(key)
    pos = jax.random.uniform(pos_key, (2,), minval=-1.0, maxval=1.0)
    target = jax.random.uniform(target_key, (2,), minval=-0.7, maxval=0.7)
    step = jnp.int32(0)
    rewards = self._rewards(pos, target)
    return State(
        data={"pos": pos, "target": target},
        obs=self._obs(pos, target, step),
        reward=jnp.float32(0.0),
        rewards=jnp.zeros_like(rewards),
        done=jnp.float32(0.0),
        metrics={},
        info={"step": step, "success": rewards[2]})

  def step(self, state: State, action: jax.Array) -> State:
    action = jnp.clip(jnp.nan_to_num(action), -1.0, 1.0)
    pos = jnp.clip(state.data["pos"] + 0.1 * action, -1.0, 1.0)
    target = state.data["target"]
    step = state.info["step"] + 1
    rewards = self._rewards(pos, target)
    return state.replace(
        data={"pos": pos, "target": target},
        obs=self._obs(pos, target, step),
        reward=rewards[2],
        rewards=rewards,
        done=(step >= self.episode_length).astype(jnp.float32),
        info={"step": step, "success": rewards[2]})
