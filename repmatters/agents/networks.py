"""Multi-task policy and critic networks (paper appendix "Agent Details").

Both networks have a shared torso and one head per task. The first dense layer of each torso is
followed by layer norm and tanh; later layers use elu. The critic squashes the actions it is fed
with tanh (the policy is an unsquashed Gaussian; the env clips actions to [-1, 1]).

Observations are dicts: 'images' u8[..., C, H, W, 3] goes through the pixel torso (3 conv layers
with 64 channels, kernels 4/3/3, stride 2, shared over cameras); every other entry is a float
vector (state features, proprioception or a frozen representation's embedding) and is
concatenated as is.
"""

import math
from typing import Any, Dict, Optional, Sequence, Tuple

import flax.linen as nn
import jax
import jax.numpy as jnp

from repmatters.agents.config import Config

Observation = Dict[str, jax.Array]


def _softplus_inverse(x: float) -> float:
  return math.log(math.expm1(x))


class MultiHeadDense(nn.Module):
  """One dense layer per task head, computed in one einsum.

  Input [..., D] (shared by all heads) or [..., K, D] (one slice per head); output [..., K, F].
  """
  num_heads: int
  features: int
  shared_input: bool
  dtype: Optional[Any] = None  # computation dtype (params stay float32); None: the inputs'

  @nn.compact
  def __call__(self, x: jax.Array) -> jax.Array:
    in_size = x.shape[-1]
    kernel_init = nn.initializers.variance_scaling(1.0, "fan_in", "truncated_normal", in_axis=-2,
                                                   out_axis=-1, batch_axis=(0,))
    kernel = self.param("kernel", kernel_init, (self.num_heads, in_size, self.features))
    bias = self.param("bias", nn.initializers.zeros, (self.num_heads, self.features))
    if self.dtype is not None:
      x, kernel, bias = (v.astype(self.dtype) for v in (x, kernel, bias))
    if self.shared_input:
      y = jnp.einsum("...d,kdf->...kf", x, kernel)
    else:
      y = jnp.einsum("...kd,kdf->...kf", x, kernel)
    return y + bias


class PixelTorso(nn.Module):
  """u8[..., C, H, W, 3] camera images -> f32[..., C * F] (conv stack shared over cameras)."""
  channels: Sequence[int] = (64, 64, 64)
  kernels: Sequence[int] = (4, 3, 3)
  stride: int = 2

  @nn.compact
  def __call__(self, images: jax.Array) -> jax.Array:
    lead = images.shape[:-4]
    num_cameras = images.shape[-4]
    x = images.reshape((-1,) + images.shape[-3:]).astype(jnp.float32) / 255.0  # [B*C, H, W, 3]
    for channels, kernel in zip(self.channels, self.kernels):
      x = nn.Conv(channels, (kernel, kernel), strides=(self.stride, self.stride),
                  padding="VALID")(x)
      x = nn.elu(x)
    x = x.reshape(x.shape[0], -1)  # [B*C, F]
    return x.reshape(lead + (num_cameras * x.shape[-1],))


class ObservationEncoder(nn.Module):
  """Observation dict -> f32[..., D]: pixel features (if any) and float vectors, in key order."""
  config: Config

  @nn.compact
  def __call__(self, obs: Observation) -> jax.Array:
    parts = []
    for name in sorted(obs):
      if name == "images":
        cfg = self.config
        parts.append(PixelTorso(cfg.conv_channels, cfg.conv_kernels, cfg.conv_stride)(obs[name]))
      else:
        parts.append(obs[name].astype(jnp.float32))
    return jnp.concatenate(parts, axis=-1)


class MultiTaskPolicy(nn.Module):
  """obs [...] -> Gaussian (mean, std), each f32[..., K, A]; mean in [-1, 1] via tanh."""
  config: Config
  num_tasks: int
  action_size: int

  @nn.compact
  def __call__(self, obs: Observation) -> Tuple[jax.Array, jax.Array]:
    cfg = self.config
    x = ObservationEncoder(cfg)(obs)  # [..., D]
    x = nn.Dense(cfg.policy_torso_size)(x)
    x = jnp.tanh(nn.LayerNorm()(x))  # [..., 512]
    h = nn.elu(MultiHeadDense(self.num_tasks, cfg.policy_head_size, shared_input=True)(x))
    out = MultiHeadDense(self.num_tasks, 2 * self.action_size, shared_input=False)(h)
    # out: [..., K, 2A]
    mean = jnp.tanh(out[..., :self.action_size])
    # softplus(0) maps to init_std, so a fresh policy has std ~ init_std.
    raw_std = out[..., self.action_size:] + _softplus_inverse(cfg.init_std - cfg.min_std)
    std = jax.nn.softplus(raw_std) + cfg.min_std
    return mean, std


class MultiTaskCritic(nn.Module):
  """Q_k(obs, a_k): obs with batch shape [*B], actions [..., *B, K, A] -> Q [..., *B, K].

  Extra leading axes of `actions` (e.g. N sampled actions) share the observation encoding; the
  first critic layer is split into an observation part (computed once per observation) and an
  action part, which is the same linear map as a dense layer on their concatenation.
  """
  config: Config
  num_tasks: int
  # Computation dtype of the per-action layers (the observation part stays float32; params are
  # float32 either way): bfloat16 for the target critic on sampled actions
  # (Config.sampled_q_dtype), whose [N, B, L+1, K, 400] activations dominate the update.
  dtype: Any = jnp.float32

  @nn.compact
  def __call__(self, obs: Observation, actions: jax.Array) -> jax.Array:
    cfg = self.config
    emb = ObservationEncoder(cfg)(obs)  # [*B, D]
    obs_part = nn.Dense(cfg.critic_torso_size, name="torso_obs")(emb)  # [*B, 400]
    act_part = nn.Dense(cfg.critic_torso_size, use_bias=False, name="torso_action",
                        dtype=self.dtype)(jnp.tanh(actions.astype(self.dtype)))  # [..., *B, K, 400]
    x = obs_part[..., None, :].astype(self.dtype) + act_part
    x = jnp.tanh(nn.LayerNorm(dtype=self.dtype)(x))
    h = nn.elu(MultiHeadDense(self.num_tasks, cfg.critic_head_size, shared_input=False,
                              dtype=self.dtype)(x))
    q = MultiHeadDense(self.num_tasks, 1, shared_input=False, dtype=self.dtype)(h)  # [..., K, 1]
    return q[..., 0].astype(jnp.float32)


# Diagonal Gaussians as (mean, std) pairs; the last axis is the action dimension.


def gaussian_log_prob(mean: jax.Array, std: jax.Array, x: jax.Array) -> jax.Array:
  """log N(x; mean, diag(std^2)) summed over the last axis."""
  z = (x - mean) / std
  return jnp.sum(-0.5 * z * z - jnp.log(std) - 0.5 * math.log(2 * math.pi), axis=-1)


def gaussian_kl_per_dim(mean_p: jax.Array, std_p: jax.Array, mean_q: jax.Array,
                        std_q: jax.Array) -> jax.Array:
  """KL(p || q) per dimension for diagonal Gaussians (no sum)."""
  var_p, var_q = jnp.square(std_p), jnp.square(std_q)
  return jnp.log(std_q / std_p) + (var_p + jnp.square(mean_p - mean_q)) / (2 * var_q) - 0.5


def gaussian_sample(key: jax.Array, mean: jax.Array, std: jax.Array,
                    sample_shape: Tuple[int, ...] = ()) -> jax.Array:
  noise = jax.random.normal(key, sample_shape + mean.shape, mean.dtype)
  return mean + std * noise


SAMPLED_Q_DTYPES = {"float32": jnp.float32, "bfloat16": jnp.bfloat16}


def make_networks(config: Config, num_tasks: int, action_size: int):
  """Returns (policy, critic, sampled-action critic) flax modules; the last has the critic's
  params and computes in Config.sampled_q_dtype."""
  if config.sampled_q_dtype not in SAMPLED_Q_DTYPES:
    raise ValueError("sampled_q_dtype must be one of %s, got %r"
                     % (sorted(SAMPLED_Q_DTYPES), config.sampled_q_dtype))
  return (MultiTaskPolicy(config, num_tasks, action_size), MultiTaskCritic(config, num_tasks),
          MultiTaskCritic(config, num_tasks, dtype=SAMPLED_Q_DTYPES[config.sampled_q_dtype]))
