"""Checkpoint round trip, loading with a selection, the synthetic source, figures."""

import jax
import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import figures
from repmatters.representations import synthetic
from repmatters.representations import train


def test_synthetic_source_is_consistent():
  src = synthetic.MovingSquares(image_size=32, batch_size=5, seed=0)
  b = next(iter(src))
  assert b["images"].shape == (5, 32, 32, 3) and b["images"].dtype == np.uint8
  assert b["factors"].shape == (5, 6) and len(src.factor_names) == 6
  np.testing.assert_allclose(b["factors"].reshape(5, 3, 2) * 32, b["object_centres"])
  for i in range(5):
    for k, name in enumerate(synthetic.OBJECTS):
      m = b["segmentation"][i] == k + 1
      assert b["object_visible"][i, k] == m.any()
      if m.any():
        assert np.all(b["images"][i][m] == synthetic.COLOURS[name])
        if k == 0:  # green is on top: its full square is visible, centred on its factor
          ys, xs = np.nonzero(m)
          np.testing.assert_allclose([xs.mean() + 0.5, ys.mean() + 0.5], b["object_centres"][i, 0],
                                     atol=0.5)
  pairs = synthetic.MovingSquares(image_size=32, batch_size=4, pairs=True, seed=0).sample()
  assert pairs["source"].shape == pairs["target"].shape == (4, 32, 32, 3)
  assert "images" not in pairs


def test_checkpoint_round_trip_and_load_with_selection(tmp_path):
  rep = representations.make("transporter", "full", image_size=16, filters=(4, 4, 8, 8),
                             refine_filters=8)
  batch = train.device_batch(synthetic.MovingSquares(16, 2, pairs=True).sample())
  state = train.create_train_state(rep, jax.random.PRNGKey(0), batch)
  state, _ = train.make_train_step(rep)(state, batch)
  meta = {"name": rep.name, "size": "full", "image_size": 16,
          "overrides": {"filters": [4, 4, 8, 8], "refine_filters": 8},
          "selection": {"small": [3, 2], "medium": list(range(16))}, "data": {}}
  ckpt = train.Checkpointer(train.checkpoint_dir(str(tmp_path)))
  ckpt.save(state, meta)
  ckpt.save(state, meta)  # re-saving the same step replaces it
  assert ckpt.latest_step() == 1
  ckpt.close()
  small, params = train.load_representation(str(tmp_path), "small")
  assert small.selection == (3, 2) and small.dim == 2
  images = batch["target"]
  full_z = np.asarray(rep.encode_full(state.params, images))
  np.testing.assert_allclose(np.asarray(small.encode(params, images)), full_z[:, [3, 2]], rtol=1e-6)
  full, _ = train.load_representation(str(tmp_path))
  assert full.dim == 20 and full.selection is None
  # A k-dim prefix of the medium selection (the scheduling study's 4 / 8 dims), with its range.
  representations.ranges.save_range(str(tmp_path), "medium", np.arange(16) - 1.0, np.arange(16))
  four, params4 = representations.load("transporter", str(tmp_path), size=4, image_size=16)
  assert four.selection == (0, 1, 2, 3) and four.dim == 4
  np.testing.assert_allclose(np.asarray(four.encode(params4, images)), full_z[:, :4], rtol=1e-6)
  np.testing.assert_allclose(four.z_min, [-1, 0, 1, 2])
  np.testing.assert_allclose(four.z_max, [0, 1, 2, 3])
  with pytest.raises(ValueError, match="no dimension selection"):
    representations.load("random_projection", "", size=4, image_size=16)
  with pytest.raises(FileNotFoundError):
    train.load_representation(str(tmp_path / "nothing"))


def test_entangled_models_do_not_resize(tmp_path):
  meta = {"name": "beta_vae_entangled", "size": "small", "image_size": 16}
  with pytest.raises(ValueError, match="separate model per size"):
    train.make_from_meta(meta, "medium")


@pytest.mark.parametrize("name", ["beta_vae_entangled", "monet", "transporter",
                                  "colour_segmentation", "random_projection"])
def test_figures(name, tmp_path):
  kw = {"transporter": dict(filters=(4, 4, 8, 8), refine_filters=8),
        "monet": dict(unet_channels=4, enc_filters=(4, 4, 4, 4), dec_filters=(4, 4, 4, 4))}
  rep = representations.make(name, "full", image_size=16, **kw.get(name, {}))
  src = synthetic.MovingSquares(16, 3, pairs=rep.paired, seed=1).sample()
  batch = train.device_batch(src)
  params = rep.init(jax.random.PRNGKey(0), batch["target" if rep.paired else "images"])
  image = figures.figure(rep, jax.device_get(rep.outputs(params, batch, jax.random.PRNGKey(0))))
  assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3
  columns = {"beta_vae_entangled": 2, "monet": 2 + 12, "transporter": 3,
             "colour_segmentation": 5, "random_projection": 1}[name]
  tile = (16 * 4 if name == "transporter" else 32) + 2
  assert image.shape[1] == columns * tile + 2 and image.shape[0] == 3 * tile + 2
  path = figures.save_png(image, str(tmp_path / "f" / "x.png"))
  from PIL import Image
  assert Image.open(path).size == (image.shape[1], image.shape[0])
