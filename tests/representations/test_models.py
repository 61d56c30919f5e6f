"""Shapes, dtypes and the interface of every representation model (small images)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import synthetic

SIZE = 32
EXPECTED_DIMS = {
    # name: (small, medium, full) dims of encode, full_dim
    "beta_vae_entangled": ((2, 16, 32), (2, 16, 32)),
    "beta_vae_disentangled": ((2, 16, 32), (32, 32, 32)),
    "monet": ((2, 16, 96), (96, 96, 96)),
    "transporter": ((2, 16, 20), (20, 20, 20)),
    "colour_segmentation": ((2, 16, 16), (16, 16, 16)),
    "random_projection": ((2, 16, 32), (2, 16, 32)),
}


# Narrow networks where only shapes matter (the widths do not change any output shape).
NARROW = {"monet": dict(unet_channels=8, enc_filters=(8, 8, 8, 8), dec_filters=(8, 8, 8, 8)),
          "transporter": dict(filters=(8, 8, 8, 8), refine_filters=8)}


@pytest.fixture(scope="module")
def images():
  return jnp.asarray(synthetic.MovingSquares(image_size=SIZE, batch_size=3, seed=1).sample()["images"])


def test_names_and_aliases():
  assert set(representations.NAMES) == set(EXPECTED_DIMS)
  assert representations.canonical_name("VAE") == "beta_vae_entangled"
  assert representations.canonical_name("color-segmentation") == "colour_segmentation"
  with pytest.raises(ValueError, match="unknown representation"):
    representations.make("pca")
  with pytest.raises(ValueError, match="size"):
    representations.make("monet", size="huge")


@pytest.mark.parametrize("name", sorted(EXPECTED_DIMS))
def test_dims_per_size(name):
  dims, full_dims = EXPECTED_DIMS[name]
  for size, dim, full_dim in zip(representations.SIZES, dims, full_dims):
    rep = representations.make(name, size, image_size=SIZE)
    assert (rep.name, rep.size, rep.dim, rep.full_dim) == (name, size, dim, full_dim)
    assert rep.trainable == (name not in ("colour_segmentation", "random_projection"))
    assert rep.paired == (name == "transporter")
    assert len(rep.dim_names) == full_dim


@pytest.mark.parametrize("name", ["beta_vae_entangled", "beta_vae_disentangled", "monet",
                                  "transporter", "colour_segmentation", "random_projection"])
def test_small_encode_and_loss(name, images):
  rep = representations.make(name, "small", image_size=SIZE, **NARROW.get(name, {}))
  params = rep.init(jax.random.PRNGKey(0), images)
  if rep.needs_selection:
    with pytest.raises(ValueError, match="with_selection"):
      rep.encode(params, images)
    rep = rep.with_selection([rep.full_dim - 1, 0])
  z = rep.encode(params, images)
  assert z.shape == (3, 2) and z.dtype == jnp.float32
  full = rep.encode_full(params, images)
  assert full.shape == (3, rep.full_dim) and full.dtype == jnp.float32
  np.testing.assert_array_equal(np.asarray(z), np.asarray(full)[:, list(rep.selection or (0, 1))])
  assert np.all(np.isfinite(np.asarray(full)))
  # encode is a pure function usable under an outer jit.
  np.testing.assert_allclose(np.asarray(jax.jit(rep.encode_full)(params, images)),
                             np.asarray(full), rtol=1e-5, atol=1e-5)
  batch = {"source": images, "target": images[::-1]} if rep.paired else {"images": images}
  loss, metrics = rep.loss(params, batch, jax.random.PRNGKey(1))
  assert loss.shape == () and np.isfinite(float(loss))
  assert all(np.isfinite(float(v)) for v in metrics.values())
  assert (float(loss) != 0.0) == rep.trainable  # MONet's Gaussian NLL may be negative


def test_selection_validation():
  rep = representations.make("transporter", "medium", image_size=SIZE)
  with pytest.raises(ValueError, match="needs 16"):
    rep.with_selection([0, 1])
  with pytest.raises(ValueError, match="out of range"):
    rep.with_selection(list(range(15)) + [20])
  sel = rep.with_selection(range(16))
  assert sel.dim == 16 and sel.selected_names[:2] == ("kp0_x", "kp0_y")


def test_transporter_keypoints_in_range_and_pixels(images):
  rep = representations.make("transporter", "full", image_size=SIZE)
  params = rep.init(jax.random.PRNGKey(0), images)
  z = np.asarray(rep.encode_full(params, images))
  assert np.all(np.abs(z) <= 1.0)
  from repmatters.representations import transporter
  feat = rep.config["feature_size"]
  assert feat == SIZE // 2
  corners = transporter.keypoints_to_pixels(jnp.asarray([[-1.0, -1.0, 1.0, 1.0]]), SIZE, feat)
  # first / last feature cell (2 px each) centres.
  np.testing.assert_allclose(np.asarray(corners), [[[1.0, 1.0], [SIZE - 1.0, SIZE - 1.0]]])


def test_monet_masks_partition_unity(images):
  rep = representations.make("monet", "full", image_size=SIZE, **NARROW["monet"])
  params = rep.init(jax.random.PRNGKey(0), images)
  out = rep.outputs(params, {"images": images}, jax.random.PRNGKey(0))
  assert out["masks"].shape == (3, 6, SIZE, SIZE)
  np.testing.assert_allclose(np.asarray(out["masks"].sum(axis=1)), 1.0, atol=1e-5)
  assert out["segmentation"].shape == (3, SIZE, SIZE)
  assert out["reconstruction"].shape == (3, SIZE, SIZE, 3)
