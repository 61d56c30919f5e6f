"""A representation of your own, plugged into repmatters: a linear autoencoder.

  z = tanh(W_e^T x + b_e),   x = flatten(image) in [0, 1];   x_hat = sigmoid(W_d^T z + b_d)

trained on the mean squared reconstruction error; one model per size (2 / 16 / 32 dims),
like the entangled beta-VAE. Register it by importing this module in-process, or, for the
binaries, through the environment (a module name on the path, or a file path):

  export REPMATTERS_REPRESENTATIONS=examples/custom_representation.py   # from the repo root
  python experiments/train_representation.py --model=linear_autoencoder --size=medium \
      --dataset_dir=runs/dataset --workdir=runs/reps/linear_autoencoder_medium --steps=20000
  python experiments/embedding_range.py --model=linear_autoencoder --size=medium \
      --representation_dir=runs/reps/linear_autoencoder_medium --dataset_dir=runs/dataset
  python experiments/train_agent.py --task=lift --aux_tasks=linear_autoencoder \
      --representation_dir=runs/reps/linear_autoencoder_medium --representation_size=16
  python experiments/train_agent.py --task=lift --inputs=linear_autoencoder \
      --representation_dir=runs/reps/linear_autoencoder_medium --representation_size=16

What a factory must give (`repmatters.representations.Representation`): pure `init_fn(rng,
images u8[B, H, W, 3])`, `encode_fn(params, images) -> f32[B, full_dim]`, `loss_fn(params,
batch, rng) -> (loss, metrics)` (batch {'images'}; {'source', 'target'} if `paired`),
`outputs_fn` (at least 'images' in [0, 1]; 'reconstruction' gets it a reconstruction error and
a figure), `optimizer_fn`, `name` and `size` as asked, `dim_names`.
"""

import jax
import jax.numpy as jnp
import optax

from repmatters import representations
from repmatters.representations import interface

NAME = "linear_autoencoder"
DIMS = {"small": 2, "medium": 16, "full": 32}


def make(size: str = "full", image_size: int = 64, learning_rate: float = 1e-3,
         init_scale: float = 1.0) -> interface.Representation:
  """The linear autoencoder at `size` ('small' | 'medium' | 'full')."""
  interface.check_size(size)
  dim = DIMS[size]

  def init_fn(rng, images):
    n = int(images.shape[1] * images.shape[2] * images.shape[3])
    k_enc, k_dec = jax.random.split(rng)
    return {"w_enc": init_scale * jax.random.normal(k_enc, (n, dim)) / jnp.sqrt(n),
            "b_enc": jnp.zeros((dim,)),
            "w_dec": init_scale * jax.random.normal(k_dec, (dim, n)) / jnp.sqrt(dim),
            "b_dec": jnp.zeros((n,))}

  def encode_fn(params, images):
    x = interface.to_float(images).reshape(images.shape[0], -1)  # [B, H*W*3]
    return jnp.tanh(x @ params["w_enc"] + params["b_enc"])       # [B, dim]

  def decode(params, z, shape):
    return jax.nn.sigmoid(z @ params["w_dec"] + params["b_dec"]).reshape(shape)

  def outputs_fn(params, batch, rng):
    del rng
    images = interface.batch_images(batch)
    x = interface.to_float(images)
    return {"images": x, "reconstruction": decode(params, encode_fn(params, images), x.shape)}

  def loss_fn(params, batch, rng):
    out = outputs_fn(params, batch, rng)
    mse = jnp.mean((out["reconstruction"] - out["images"]) ** 2)
    return mse, {"loss": mse, "reconstruction_mse": mse}

  return interface.Representation(
      name=NAME, size=size, dim=dim, full_dim=dim, trainable=True, paired=False,
      image_size=image_size,
      config=dict(dim=dim, learning_rate=learning_rate, init_scale=init_scale, batch_size=32),
      init_fn=init_fn, encode_fn=encode_fn, loss_fn=loss_fn, outputs_fn=outputs_fn,
      optimizer_fn=lambda: optax.adam(learning_rate),
      dim_names=tuple(f"z{i}" for i in range(dim)))


representations.register(NAME, make, replace=True)
