"""Batched env with auto-reset to fresh random initial states."""

from typing import Any

import jax
import jax.numpy as jnp

from repmatters.sim.types import State


def tree_select(mask: jax.Array, on_true: Any, on_false: Any) -> Any:
  """Per-env select: mask bool[N] picks `on_true` where set, leaf by leaf.

  Leaves without a leading env axis of size N (MJX-Warp Data keeps some buffers shared by all
  worlds, e.g. its contact arrays) are taken from `on_false`: they are scratch space that the next
  physics step recomputes.
  """

  def sel(a, b):
    if a.ndim == 0 or a.shape[0] != mask.shape[0]:
      return b
    m = jnp.reshape(mask, mask.shape + (1,) * (a.ndim - mask.ndim))
    return jnp.where(m, a, b)

  return jax.tree.map(sel, on_true, on_false)


class BatchEnv:
  """vmaps a single env over `num_envs` and auto-resets finished episodes.

  `reset(key) -> State[N]`, `step(state, action[N, A]) -> State[N]` (both jittable).
  `step` returns the transition's own rewards / done / metrics; where `done` is 1, `state`
  (data, obs, info) is replaced by a fresh random initial state drawn with `env.reset`, and the
  observation the episode ended on is kept in `state.info['final_obs']`. The fresh states are only
  computed when some env is done (`lax.cond` at batch level), so resets cost nothing between
  episode ends.
  """

  def __init__(self, env, num_envs: int):
    self.env = env
    self.num_envs = num_envs
    for name in ("task_names", "main_task", "action_size", "mj_model", "mjx_model"):
      if hasattr(env, name):
        setattr(self, name, getattr(env, name))

  def reset(self, key: jax.Array) -> State:
    keys = jax.random.split(key, self.num_envs)
    state = jax.vmap(self.env.reset)(keys)
    info = dict(state.info)
    info["final_obs"] = state.obs
    info["reset_key"] = jax.random.fold_in(key, 1)
    return state.replace(info=info)

  def step(self, state: State, action: jax.Array) -> State:
    info = dict(state.info)
    reset_key = info.pop("reset_key")
    info.pop("final_obs")
    stepped = jax.vmap(self.env.step)(state.replace(info=info), action)
    done = stepped.done > 0.5
    reset_key, sub = jax.random.split(reset_key)

    def do_reset(s):
      fresh = jax.vmap(self.env.reset)(jax.random.split(sub, self.num_envs))
      merged = tree_select(done, fresh.replace(reward=s.reward, rewards=s.rewards, done=s.done,
                                               metrics=s.metrics), s)
      return merged

    out = jax.lax.cond(jnp.any(done), do_reset, lambda s: s, stepped)
    out_info = dict(out.info)
    out_info["final_obs"] = stepped.obs
    out_info["reset_key"] = reset_key
    return out.replace(info=out_info)
