"""Random projection (Bingham & Mannila 2001): z = tanh(M^T flatten(I)); no training.

M is f32[H*W*3, d] drawn once from a fixed seed: a normal with standard deviation
1/sqrt(H*W*3) truncated at two standard deviations (the TensorFlow
truncated-normal initialiser convention). I is the image scaled to [0, 1] (with
raw 0..255 values tanh would saturate everywhere). A separate matrix per size
(entangled): d = 2 / 16 / 32. The rng passed to `init` is ignored so every run
gets the same projection for a given (seed, image size, d).
"""

import jax
import jax.numpy as jnp
import optax

from repmatters.representations import interface

DIMS = {"small": 2, "medium": 16, "full": 32}


def projection_matrix(seed: int, input_size: int, dim: int) -> jax.Array:
  """f32[input_size, dim] truncated normal, std 1/sqrt(input_size) before truncation."""
  std = 1.0 / jnp.sqrt(jnp.float32(input_size))
  key = interface.rbg_key(seed)  # fast to compile on CPU (see interface.rbg_key)
  return std * jax.random.truncated_normal(key, -2.0, 2.0, (input_size, dim), jnp.float32)


def make(size: str = "full", image_size: int = 128, dim: int = None,
         seed: int = 0) -> interface.Representation:
  interface.check_size(size)
  dim = DIMS[size] if dim is None else dim

  def init_fn(rng, images):
    del rng
    input_size = int(images.shape[1] * images.shape[2] * images.shape[3])
    return {"projection": projection_matrix(seed, input_size, dim)}

  def encode_fn(params, images):
    x = interface.to_float(images).reshape(images.shape[0], -1)  # [B, H*W*3]
    return jnp.tanh(x @ params["projection"])  # [B, d]

  def outputs_fn(params, batch, rng):
    del rng
    images = interface.batch_images(batch)
    return {"images": interface.to_float(images), "z": encode_fn(params, images)}

  return interface.Representation(
      name="random_projection", size=size, dim=dim, full_dim=dim, trainable=False,
      paired=False, image_size=image_size, config=dict(dim=dim, seed=seed, image_size=image_size),
      init_fn=init_fn, encode_fn=encode_fn, loss_fn=interface.untrainable_loss,
      outputs_fn=outputs_fn, optimizer_fn=optax.identity,
      dim_names=tuple(f"p{i}" for i in range(dim)))
