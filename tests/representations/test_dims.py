"""Named dims of a full embedding (`representations.load(..., dims=)`, --representation_dims)."""

import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import ranges


def _images(n=3, size=16):
  return np.random.default_rng(0).integers(0, 255, (n, size, size, 3), dtype=np.uint8)


def test_dims_pick_those_columns_of_the_full_embedding_in_their_order():
  full, params = representations.load("colour_segmentation", "", image_size=16)
  rep, _ = representations.load("colour_segmentation", "", image_size=16, dims=(5, 0, 9))
  assert rep.dim == 3 and rep.selection == (5, 0, 9)
  z_full = np.asarray(full.encode(params, _images()))                  # [B, full_dim]
  np.testing.assert_allclose(np.asarray(rep.encode(params, _images())), z_full[:, [5, 0, 9]])
  assert rep.z_min is None  # no directory, so no range


def test_the_range_of_named_dims_comes_from_the_selections_that_hold_them(tmp_path):
  d = str(tmp_path)
  small = representations.make("colour_segmentation", "small", image_size=16).selection
  n = representations.make("colour_segmentation", "full", image_size=16).full_dim
  other = [i for i in range(n) if i not in small][0]
  low, high = -np.arange(n) - 1.0, np.arange(n) + 1.0          # a range per full dim  # [n]
  ranges.save_range(d, "small", low[list(small)], high[list(small)])
  rep, _ = representations.load("colour_segmentation", d, image_size=16, dims=(small[1],))
  np.testing.assert_allclose(rep.z_min, low[[small[1]]])
  np.testing.assert_allclose(rep.z_max, high[[small[1]]])
  rep, _ = representations.load("colour_segmentation", d, image_size=16, dims=(small[0], other))
  assert rep.z_min is None and rep.z_max is None  # no saved range holds `other`
  # colour segmentation's medium is its whole 16-d embedding
  ranges.save_range(d, "medium", low[:16], high[:16])
  rep, _ = representations.load("colour_segmentation", d, image_size=16, dims=(other, small[0]))
  np.testing.assert_allclose(rep.z_min, low[[other, small[0]]])
  np.testing.assert_allclose(rep.z_max, high[[other, small[0]]])
  # A full range, when written, is used as it is.
  ranges.save_range(d, "full", low * 10, high * 10)
  rep, _ = representations.load("colour_segmentation", d, image_size=16, dims=(other, 0))
  np.testing.assert_allclose(rep.z_min, 10 * low[[other, 0]])
  np.testing.assert_allclose(rep.z_max, 10 * high[[other, 0]])


@pytest.mark.parametrize("kwargs, match", [
    ({"dims": (0, 0)}, "distinct"),
    ({"dims": ()}, "distinct"),
    ({"dims": (0, 10_000)}, r"out of range"),
    ({"dims": (0, 1), "size": "small"}, "leave the size out"),
])
def test_bad_dims_are_refused_with_the_reason(kwargs, match):
  with pytest.raises(ValueError, match=match):
    representations.load("colour_segmentation", "", image_size=16, **kwargs)
