"""A few training steps reduce the beta-VAE losses."""

import jax.numpy as jnp
import optax
import pytest

from repmatters import representations
from tests.representations import train_utils


@pytest.mark.parametrize("name", ["beta_vae_entangled", "beta_vae_disentangled"])
def test_vae_loss_decreases(name):
  rep = representations.make(name, "small", image_size=32, learning_rate=1e-3)
  batch = train_utils.fixed_batch(rep)
  before, after = train_utils.loss_before_after(rep, 30, batch)
  # The Bernoulli NLL of continuous targets has a floor: sum_pixels BCE(x, x) per image.
  x = batch["images"].astype(jnp.float32) / 255.0
  logit = jnp.log(jnp.clip(x, 1e-6, 1 - 1e-6)) - jnp.log(jnp.clip(1 - x, 1e-6, 1 - 1e-6))
  floor = float(jnp.mean(jnp.sum(optax.sigmoid_binary_cross_entropy(logit, x), axis=(1, 2, 3))))
  assert floor < after < before
  assert after - floor < 0.8 * (before - floor), (floor, before, after)


def test_betas():
  assert representations.make("beta_vae_entangled").config["beta"] == 1.0
  assert representations.make("beta_vae_disentangled").config["beta"] == 8.0
  assert representations.make("beta_vae_disentangled", beta=4).config["beta"] == 4.0
