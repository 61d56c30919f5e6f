"""Embedding ranges over a dataset: min / max, constant dims, saved beside the representation."""

import jax.numpy as jnp
import numpy as np

from repmatters import representations
from repmatters.representations import ranges


def test_estimate_save_load_and_constant_dims(tmp_path):
  def encode(params, images):
    x = images.astype(np.float32).mean(axis=(1, 2, 3))            # [B]
    return jnp.stack([x * params, -x, jnp.full_like(x, 3.0)], -1)   # dim 2 never varies

  rng = np.random.default_rng(0)
  batches = [{"images": rng.integers(0, 255, (4, 8, 8, 3), dtype=np.uint8)} for _ in range(3)]
  means = np.concatenate([b["images"].astype(np.float32).mean(axis=(1, 2, 3)) for b in batches])
  z_min, z_max, n = ranges.estimate_range(encode, 2.0, batches)
  assert n == 12
  np.testing.assert_allclose(z_min, [2 * means.min(), -means.max(), 3.0], rtol=1e-6)
  np.testing.assert_allclose(z_max, [2 * means.max(), -means.min(), 3.0], rtol=1e-6)
  np.testing.assert_array_equal(ranges.constant_dims(z_min, z_max), [2])
  ranges.save_range(str(tmp_path), "small", z_min, z_max, {"frames": n})
  lo, hi = ranges.load_range(str(tmp_path), "small")
  np.testing.assert_allclose(lo, z_min)
  assert ranges.load_range(str(tmp_path), "medium") is None
  # representations.load attaches the saved range.
  ranges.save_range(str(tmp_path), "small", [0.0, 0.1], [1.0, 0.9])
  rep, _ = representations.load("random_projection", str(tmp_path), size="small", image_size=8)
  np.testing.assert_allclose(rep.z_min, [0.0, 0.1])
  np.testing.assert_allclose(rep.z_max, [1.0, 0.9])
  assert rep.dim == 2
