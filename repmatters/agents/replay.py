"""A device-resident, time-major ring buffer of per-env trajectories.

Every leaf of `data` has shape [S, N, ...]: S time slots of N envs (S = capacity // N). One
insert writes U consecutive time steps of all envs. Sequences of L + 1 steps are sampled from
one env at a random start among the slots holding data in chronological order (they never wrap
over the write head); episode ends inside a sequence are handled by the learner's mask
(retrace.py), so every stored step of every task is usable (hindsight: each task learns from
all data, whichever intention produced it).
"""

from typing import Any

import jax
import jax.numpy as jnp
from flax import struct


@struct.dataclass
class ReplayState:
  data: Any  # pytree, leaves [S, N, ...]
  insert_index: jax.Array  # int32[] next time slot to write
  size: jax.Array  # int32[] time slots holding data (<= S)

  @property
  def num_slots(self) -> int:
    return jax.tree.leaves(self.data)[0].shape[0]

  @property
  def num_envs(self) -> int:
    return jax.tree.leaves(self.data)[0].shape[1]


def init(example_step: Any, capacity: int, num_envs: int) -> ReplayState:
  """example_step: one time step of all envs (leaves [N, ...]); capacity in env steps."""
  num_slots = max(capacity // num_envs, 2)

  def zeros(x):
    x = jnp.asarray(x)
    if x.shape[:1] != (num_envs,):
      raise ValueError("replay leaves need a leading env axis of %d, got %s" % (num_envs, x.shape))
    return jnp.zeros((num_slots,) + x.shape, x.dtype)

  return ReplayState(data=jax.tree.map(zeros, example_step), insert_index=jnp.int32(0),
                     size=jnp.int32(0))


def insert(state: ReplayState, steps: Any) -> ReplayState:
  """Writes U time steps of all envs: leaves [U, N, ...]."""
  num_steps = jax.tree.leaves(steps)[0].shape[0]
  slots = (state.insert_index + jnp.arange(num_steps)) % state.num_slots  # [U]
  data = jax.tree.map(lambda buf, x: buf.at[slots].set(x.astype(buf.dtype)), state.data, steps)
  return ReplayState(data=data, insert_index=(state.insert_index + num_steps) % state.num_slots,
                     size=jnp.minimum(state.size + num_steps, state.num_slots))


def can_sample(state: ReplayState, length: int) -> jax.Array:
  return state.size >= length


def sample_sequences(state: ReplayState, key: jax.Array, batch_size: int, length: int) -> Any:
  """B sequences of `length` consecutive steps of one env each: leaves [B, length, ...].

  Needs state.size >= length (see `can_sample`).
  """
  time_key, env_key = jax.random.split(key)
  oldest = (state.insert_index - state.size) % state.num_slots
  num_starts = jnp.maximum(state.size - length + 1, 1)
  offsets = jax.random.randint(time_key, (batch_size,), 0, num_starts)  # [B]
  times = (oldest + offsets[:, None] + jnp.arange(length)[None, :]) % state.num_slots  # [B, L]
  envs = jax.random.randint(env_key, (batch_size, 1), 0, state.num_envs)  # [B, 1]
  return jax.tree.map(lambda buf: buf[times, envs], state.data)


def sample_sequences_per_shard(state: ReplayState, key: jax.Array, batch_size: int, length: int,
                               num_shards: int) -> Any:
  """As `sample_sequences`, but the N envs are split into `num_shards` equal blocks and block d
  gives batch rows [d * B / D, (d + 1) * B / D), so a replay sharded along its env axis is read
  without moving it between devices. Leaves [B, length, ...]."""
  num_envs = state.num_envs
  if num_envs % num_shards or batch_size % num_shards:
    raise ValueError("num_envs (%d) and batch_size (%d) must be divisible by %d shards"
                     % (num_envs, batch_size, num_shards))
  blocks = jax.tree.map(lambda buf: buf.reshape(
      (buf.shape[0], num_shards, num_envs // num_shards) + buf.shape[2:]), state.data)

  def one_shard(data, k):
    shard = ReplayState(data=data, insert_index=state.insert_index, size=state.size)
    return sample_sequences(shard, k, batch_size // num_shards, length)  # [B/D, length, ...]

  keys = jax.random.split(key, num_shards)  # blocks leaves [S, D, N/D, ...]
  batch = jax.vmap(one_shard, in_axes=(1, 0))(blocks, keys)  # [D, B/D, length, ...]
  return jax.tree.map(lambda x: x.reshape((batch_size,) + x.shape[2:]), batch)
