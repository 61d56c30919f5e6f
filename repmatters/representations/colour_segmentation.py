"""Colour segmentation (Hertweck et al. 2020), the paper's appendix formula; no training.

For each colour range c (a hue bracket plus minimum saturation and value) the
binary mask 1_c[y, x] of one camera image gives the column profile
m_x[x] = max_y 1_c[y, x] and the row profile m_y[y] = max_x 1_c[y, x]. The
appendix writes z_x = 1/W sum_x x m_x[x]; read as the paper's text says ("the mean
location of the mask along each of the image's axes"), that is the mean of the
pixel index x weighted by the column profile, normalised by W:

  z_x = sum_x x m_x[x] / (W sum_x m_x[x]),   z_y = sum_y y m_y[y] / (H sum_y m_y[y]),

in [0, 1). The variances (main text: "mean and variance") use the same weights:
  v_x = sum_x m_x[x] (x / W - z_x)^2 / sum_x m_x[x], likewise v_y.
An empty mask gives 0 for all four (the value the literal formula gives).

Embedding per image: for each range, in order, (z_x, z_y, v_x, v_y). The default
ranges partition the saturated hues into four brackets, green / yellow / blue
(the three cubes) and red (e.g. the arm), so full = medium = 16 dims; small is
(z_x, z_y) of green, the lift task's cube.
"""

from typing import Mapping, Sequence, Tuple

import jax
import jax.numpy as jnp
import optax

from repmatters.representations import interface

# name -> (hue min, hue max) in degrees (min > max wraps through 0), min saturation, min value.
DEFAULT_RANGES: Mapping[str, Tuple[float, float, float, float]] = {
    "green": (80.0, 170.0, 0.35, 0.15),
    "yellow": (40.0, 75.0, 0.35, 0.15),
    "blue": (190.0, 265.0, 0.35, 0.15),
    "red": (340.0, 20.0, 0.35, 0.15),
}
STATS = ("mean_x", "mean_y", "var_x", "var_y")


def rgb_to_hsv(rgb: jax.Array) -> jax.Array:
  """f32[..., 3] in [0, 1] -> (hue in degrees [0, 360), saturation, value) f32[..., 3]."""
  r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
  maxc = jnp.max(rgb, axis=-1)
  minc = jnp.min(rgb, axis=-1)
  delta = maxc - minc
  safe = jnp.where(delta > 0, delta, 1.0)
  h = jnp.where(maxc == r, jnp.mod((g - b) / safe, 6.0),
                jnp.where(maxc == g, (b - r) / safe + 2.0, (r - g) / safe + 4.0))
  h = jnp.where(delta > 0, 60.0 * h, 0.0)
  s = jnp.where(maxc > 0, delta / jnp.where(maxc > 0, maxc, 1.0), 0.0)
  return jnp.stack([h, s, maxc], axis=-1)


def colour_masks(images: jax.Array, ranges: Sequence[Tuple[float, float, float, float]]) -> jax.Array:
  """u8[B, H, W, 3] -> bool[B, R, H, W], one mask per colour range."""
  hsv = rgb_to_hsv(interface.to_float(images))
  h, s, v = hsv[..., 0], hsv[..., 1], hsv[..., 2]
  masks = []
  for h_min, h_max, s_min, v_min in ranges:
    if h_min <= h_max:
      in_hue = (h >= h_min) & (h <= h_max)
    else:
      in_hue = (h >= h_min) | (h <= h_max)
    masks.append(in_hue & (s >= s_min) & (v >= v_min))
  return jnp.stack(masks, axis=1)


def _profile_stats(profile: jax.Array, length: int):
  """profile f32[..., L] of 0/1 -> weighted mean and variance of index/L (0 when empty)."""
  pos = jnp.arange(length, dtype=jnp.float32) / length
  count = jnp.sum(profile, axis=-1)
  safe = jnp.maximum(count, 1.0)
  mean = jnp.sum(profile * pos, axis=-1) / safe
  var = jnp.sum(profile * (pos - mean[..., None]) ** 2, axis=-1) / safe
  empty = count == 0
  return jnp.where(empty, 0.0, mean), jnp.where(empty, 0.0, var)


def mask_statistics(masks: jax.Array) -> jax.Array:
  """bool[B, R, H, W] -> f32[B, R, 4] of (z_x, z_y, v_x, v_y)."""
  m = masks.astype(jnp.float32)
  h, w = m.shape[-2:]
  col = jnp.max(m, axis=-2)  # [B, R, W]: max over y
  row = jnp.max(m, axis=-1)  # [B, R, H]: max over x
  mx, vx = _profile_stats(col, w)
  my, vy = _profile_stats(row, h)
  return jnp.stack([mx, my, vx, vy], axis=-1)


def make(size: str = "full", image_size: int = 128,
         colour_ranges: Mapping[str, Tuple[float, float, float, float]] = None
         ) -> interface.Representation:
  interface.check_size(size)
  colour_ranges = dict(DEFAULT_RANGES if colour_ranges is None else colour_ranges)
  names = tuple(colour_ranges)
  ranges = tuple(tuple(float(v) for v in colour_ranges[n]) for n in names)
  full_dim = 4 * len(names)

  def encode_fn(params, images):
    del params
    stats = mask_statistics(colour_masks(images, ranges))
    return stats.reshape(stats.shape[0], -1)  # [B, 4R]

  def defined_fn(params, images):  # a colour's four statistics are defined where it is seen
    del params
    seen = jnp.any(colour_masks(images, ranges), axis=(-2, -1))  # [B, R]
    return jnp.repeat(seen, len(STATS), axis=-1)  # [B, 4R]

  def outputs_fn(params, batch, rng):
    del params, rng
    images = interface.batch_images(batch)
    return {"images": interface.to_float(images),
            "colour_masks": colour_masks(images, ranges).astype(jnp.float32)}

  dim_names = tuple(f"{n}_{s}" for n in names for s in STATS)
  selection = None
  if size == "small":
    if "green" not in names:
      raise ValueError("the small colour segmentation model needs a 'green' range")
    g = names.index("green")
    selection = (4 * g, 4 * g + 1)
  elif size == "medium" and full_dim != 16:
    selection = tuple(range(min(16, full_dim)))
  config = dict(colour_ranges={n: list(r) for n, r in zip(names, ranges)},
                image_size=image_size)
  return interface.Representation(
      name="colour_segmentation", size=size,
      dim=len(selection) if selection is not None else full_dim, full_dim=full_dim,
      trainable=False, paired=False, image_size=image_size, config=config,
      init_fn=lambda rng, images: {}, encode_fn=encode_fn, loss_fn=interface.untrainable_loss,
      outputs_fn=outputs_fn, optimizer_fn=optax.identity,
      dim_names=dim_names, selection=selection, defined_fn=defined_fn)
