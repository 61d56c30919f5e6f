"""Colour segmentation against hand-computed cases."""

import colorsys

import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import representations
from repmatters.representations import colour_segmentation as cs

GREEN = (25, 190, 40)
YELLOW = (240, 205, 15)
BLUE = (25, 75, 230)
RED = (190, 30, 25)
FLOOR = (140, 128, 115)  # low saturation: in no range


def image(cells, h=8, w=8):
  img = np.full((h, w, 3), FLOOR, np.uint8)
  for (y, x), c in cells.items():
    img[y, x] = c
  return img


def test_hsv_matches_colorsys():
  rgb = np.random.RandomState(0).rand(200, 3).astype(np.float32)
  rgb[:5] = [[1, 0, 0], [0, 1, 0], [0, 0, 1], [0.5, 0.5, 0.5], [0, 0, 0]]
  hsv = np.asarray(cs.rgb_to_hsv(jnp.asarray(rgb)))
  want = np.array([colorsys.rgb_to_hsv(*p) for p in rgb])
  np.testing.assert_allclose(hsv[:, 0], want[:, 0] * 360.0, atol=1e-3)
  np.testing.assert_allclose(hsv[:, 1:], want[:, 1:], atol=1e-5)


def test_rectangle_mean_and_variance():
  # Green 2 x 3 rectangle: rows 2-3, columns 3-5 of an 8 x 8 image.
  cells = {(y, x): GREEN for y in (2, 3) for x in (3, 4, 5)}
  rep = representations.make("colour_segmentation", "full", image_size=8)
  z = np.asarray(rep.encode({}, jnp.asarray(image(cells))[None]))[0]
  assert rep.dim_names[:4] == ("green_mean_x", "green_mean_y", "green_var_x", "green_var_y")
  np.testing.assert_allclose(z[:4], [4 / 8, 2.5 / 8, (2 / 3) / 64, 0.25 / 64], atol=1e-6)
  np.testing.assert_array_equal(z[4:], 0.0)  # yellow, blue, red absent


def test_column_profile_semantics():
  # An L of 4 pixels: column 0 (rows 0-2) and (row 0, column 1). The appendix formula
  # weights columns by max over y, so mean x = (0 + 1) / 2 / W, not the pixel mean 1/4 / W;
  # rows 0, 1, 2 all occupied: mean y = 1 / H.
  cells = {(0, 0): BLUE, (1, 0): BLUE, (2, 0): BLUE, (0, 1): BLUE}
  stats = np.asarray(cs.mask_statistics(
      cs.colour_masks(jnp.asarray(image(cells))[None], [cs.DEFAULT_RANGES["blue"]])))[0, 0]
  np.testing.assert_allclose(stats, [0.5 / 8, 1 / 8, 0.25 / 64, (2 / 3) / 64], atol=1e-6)


def test_each_colour_range_and_small_selection():
  cells = {(1, 6): GREEN, (5, 2): YELLOW, (7, 7): BLUE, (0, 0): RED}
  img = jnp.asarray(image(cells))[None]
  full = representations.make("colour_segmentation", "full", image_size=8)
  z = np.asarray(full.encode({}, img))[0].reshape(4, 4)
  np.testing.assert_allclose(z[:, :2], [[6 / 8, 1 / 8], [2 / 8, 5 / 8], [7 / 8, 7 / 8], [0, 0]])
  np.testing.assert_array_equal(z[:, 2:], 0.0)  # single pixels: no spread
  small = representations.make("colour_segmentation", "small", image_size=8)
  assert small.dim == 2 and small.selected_names == ("green_mean_x", "green_mean_y")
  np.testing.assert_allclose(np.asarray(small.encode({}, img))[0], [6 / 8, 1 / 8])
  masks = np.asarray(full.outputs({}, {"images": img}, None)["colour_masks"])
  assert masks.shape == (1, 4, 8, 8) and masks.sum() == 4


def test_dark_and_grey_pixels_are_not_colours():
  img = image({(3, 3): (5, 30, 8), (4, 4): (128, 128, 128)})  # too dark green, grey
  masks = np.asarray(cs.colour_masks(jnp.asarray(img)[None], list(cs.DEFAULT_RANGES.values())))
  assert not masks.any()


def test_synthetic_squares_are_found():
  from repmatters.representations import synthetic
  batch = synthetic.MovingSquares(image_size=32, batch_size=6, seed=3).sample()
  rep = representations.make("colour_segmentation", "full", image_size=32)
  z = np.asarray(rep.encode({}, jnp.asarray(batch["images"]))).reshape(6, 4, 4)
  seg = batch["segmentation"]
  for i in range(6):
    for k in range(3):  # green, yellow, blue labels 1, 2, 3
      ys, xs = np.nonzero(seg[i] == k + 1)
      if len(xs):
        np.testing.assert_allclose(z[i, k, 0], np.unique(xs).mean() / 32, atol=1e-6)
        np.testing.assert_allclose(z[i, k, 1], np.unique(ys).mean() / 32, atol=1e-6)


def test_a_colour_out_of_view_marks_its_statistics_undefined():
  """defined(): a colour's four statistics have a value only where its mask is not empty (an
  empty mask reads 0, the bottom of a mean's range); models without defined_fn: all True."""
  img = jnp.asarray(np.stack([image({(1, 6): GREEN, (5, 2): YELLOW}), image({(7, 7): BLUE})]))
  full = representations.make("colour_segmentation", "full", image_size=8)
  assert full.marks_undefined
  seen = np.asarray(full.defined({}, img))
  assert seen.shape == (2, 16) and seen.dtype == bool
  np.testing.assert_array_equal(seen.reshape(2, 4, 4), np.repeat(
      np.array([[1, 1, 0, 0], [0, 0, 1, 0]], bool)[:, :, None], 4, axis=-1))
  small = representations.make("colour_segmentation", "small", image_size=8)
  np.testing.assert_array_equal(np.asarray(small.defined({}, img)), [[True, True], [False, False]])
  projection = representations.make("random_projection", "small", image_size=8)
  params = projection.init(jnp.zeros(2, jnp.uint32), img)
  assert not projection.marks_undefined
  np.testing.assert_array_equal(np.asarray(projection.defined(params, img)), True)


@pytest.mark.parametrize("size", ["full", "small"])
def test_encode_defined_is_encode_and_defined_in_one_call(size):
  img = jnp.asarray(np.stack([image({(1, 6): GREEN, (5, 2): YELLOW}), image({(7, 7): BLUE})]))
  rep = representations.make("colour_segmentation", size, image_size=8)
  z, defined = rep.encode_defined({}, img)
  np.testing.assert_array_equal(np.asarray(z), np.asarray(rep.encode({}, img)))
  np.testing.assert_array_equal(np.asarray(defined), np.asarray(rep.defined({}, img)))
