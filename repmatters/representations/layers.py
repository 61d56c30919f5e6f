"""Small layers shared by the models."""

import flax.linen as nn
import jax
import jax.numpy as jnp


class InstanceNorm(nn.Module):
  """Normalises each channel over the spatial axes of each image (learned scale, bias)."""
  epsilon: float = 1e-5

  @nn.compact
  def __call__(self, x):  # x: f32[B, H, W, C]
    return nn.LayerNorm(epsilon=self.epsilon, reduction_axes=(-3, -2), feature_axes=-1)(x)


def coordinate_grid(height: int, width: int) -> jax.Array:
  """f32[H, W, 2] of (x, y) in [-1, 1] at pixel centres of the grid."""
  ys = jnp.linspace(-1.0, 1.0, height)
  xs = jnp.linspace(-1.0, 1.0, width)
  yy, xx = jnp.meshgrid(ys, xs, indexing="ij")
  return jnp.stack([xx, yy], axis=-1)


def upsample2(x: jax.Array, method: str = "nearest") -> jax.Array:
  """[B, H, W, C] -> [B, 2H, 2W, C]."""
  b, h, w, c = x.shape
  return jax.image.resize(x, (b, 2 * h, 2 * w, c), method=method)
