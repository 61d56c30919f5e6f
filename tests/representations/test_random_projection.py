"""Random projection against hand-computed cases."""

import jax
import jax.numpy as jnp
import numpy as np

from repmatters import representations
from repmatters.representations import random_projection


def test_hand_computed_projection():
  rep = representations.make("random_projection", "small", image_size=2)
  img = np.arange(12, dtype=np.uint8).reshape(1, 2, 2, 3) * 20
  params = rep.init(jax.random.PRNGKey(123), jnp.asarray(img))
  m = np.asarray(params["projection"])
  assert m.shape == (12, 2)
  want = np.tanh((img.reshape(-1) / 255.0) @ m)
  np.testing.assert_allclose(np.asarray(rep.encode(params, jnp.asarray(img)))[0], want, rtol=1e-5)
  # A black image projects to exactly zero.
  np.testing.assert_array_equal(np.asarray(rep.encode(params, jnp.zeros((1, 2, 2, 3), jnp.uint8))), 0.0)


def test_matrix_is_fixed_truncated_normal():
  n = 64 * 64 * 3
  m = np.asarray(random_projection.projection_matrix(0, n, 32))
  std = 1.0 / np.sqrt(n)
  assert np.abs(m).max() <= 2.0 * std + 1e-9  # truncated at two standard deviations
  # the std of a unit normal truncated at +-2 is 0.8796.
  np.testing.assert_allclose(m.std(), 0.8796 * std, rtol=0.02)
  assert abs(m.mean()) < 0.01 * std
  rep = representations.make("random_projection", "full", image_size=64)
  img = jnp.zeros((1, 64, 64, 3), jnp.uint8)
  a = rep.init(jax.random.PRNGKey(0), img)["projection"]
  b = rep.init(jax.random.PRNGKey(99), img)["projection"]
  np.testing.assert_array_equal(np.asarray(a), np.asarray(b))  # rng ignored: fixed seed
  # The same draw; under jit XLA may round the scale product differently (3.7e-9 seen on CPU
  # without LLVM optimisation, 2026-12-18).
  np.testing.assert_allclose(np.asarray(a), m, rtol=1e-6, atol=0)


def test_dims_per_size_and_bounded():
  img = jnp.asarray(np.random.RandomState(0).randint(0, 256, (5, 16, 16, 3)), jnp.uint8)
  for size, dim in (("small", 2), ("medium", 16), ("full", 32)):
    rep = representations.make("random_projection", size, image_size=16)
    z = np.asarray(rep.encode(rep.init(None, img), img))
    assert z.shape == (5, dim) and np.all(np.abs(z) < 1.0)
    assert z.std() > 0.05  # not saturated, not constant
