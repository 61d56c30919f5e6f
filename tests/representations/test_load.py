"""`representations.load`, the agent-facing loader: sizes, untrained models, clear errors."""

import numpy as np
import pytest

from repmatters import representations


def test_size_names():
  assert representations.size_name(2) == "small"
  assert representations.size_name(16) == "medium"
  assert representations.size_name(0) == representations.size_name(None) == "full"
  assert representations.size_name("medium") == "medium"
  assert representations.size_name(4) == representations.size_name(8) == "medium"  # prefixes
  with pytest.raises(ValueError, match="2 \\(small\\)"):
    representations.size_name(20)


def test_untrained_models_load_without_a_directory():
  images = np.random.default_rng(0).integers(0, 255, (3, 32, 32, 3), dtype=np.uint8)
  rep, params = representations.load("random_projection", size=16, image_size=32)
  z = np.asarray(rep.encode(params, images))
  assert z.shape == (3, 16) and np.all(np.abs(z) <= 1.0)
  rep, params = representations.load("colour", size="small", image_size=32)
  assert rep.encode(params, images).shape == (3, 2)


def test_trained_model_needs_its_checkpoint():
  with pytest.raises(ValueError, match="pass the directory"):
    representations.load("monet", size="full")
  with pytest.raises(ValueError, match="unknown representation"):
    representations.load("pca")
