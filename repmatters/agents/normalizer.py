"""Running mean / variance of the float observation entries (images are left alone)."""

from typing import Dict

import jax
import jax.numpy as jnp
from flax import struct

CLIP = 5.0


@struct.dataclass
class NormalizerState:
  mean: Dict[str, jax.Array]  # per float entry, f32[D]
  var: Dict[str, jax.Array]
  count: jax.Array  # f32[]


def _is_vector(x: jax.Array) -> bool:
  return jnp.issubdtype(x.dtype, jnp.floating)


def init(example_obs: Dict[str, jax.Array]) -> NormalizerState:
  """example_obs: one observation (no batch axis)."""
  keys = [k for k, x in example_obs.items() if _is_vector(x)]
  return NormalizerState(
      mean={k: jnp.zeros(example_obs[k].shape, jnp.float32) for k in keys},
      var={k: jnp.ones(example_obs[k].shape, jnp.float32) for k in keys},
      count=jnp.float32(0.0))


def update(state: NormalizerState, batch: Dict[str, jax.Array]) -> NormalizerState:
  """Merges the statistics of a batch whose leaves are [..., D] (parallel Welford)."""
  mean, var = {}, {}
  count = None
  for k in state.mean:
    x = batch[k].reshape((-1,) + state.mean[k].shape).astype(jnp.float32)  # [M, D]
    x = jnp.nan_to_num(x)
    batch_count = x.shape[0]
    batch_mean = jnp.mean(x, axis=0)
    batch_var = jnp.var(x, axis=0)
    total = state.count + batch_count
    delta = batch_mean - state.mean[k]
    mean[k] = state.mean[k] + delta * batch_count / total
    m2 = (state.var[k] * state.count + batch_var * batch_count +
          jnp.square(delta) * state.count * batch_count / total)
    var[k] = m2 / total
    count = total
  if count is None:
    return state
  return NormalizerState(mean=mean, var=var, count=count)


def normalize(state: NormalizerState, obs: Dict[str, jax.Array],
              enabled: bool = True) -> Dict[str, jax.Array]:
  """Standardises the float entries of obs (any batch shape) and clips them to +-CLIP."""
  if not enabled:
    return obs
  out = dict(obs)
  for k in state.mean:
    x = (obs[k] - state.mean[k]) / jnp.sqrt(state.var[k] + 1e-6)
    out[k] = jnp.clip(x, -CLIP, CLIP)
  return out
