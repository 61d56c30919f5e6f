"""Figure-2-style PNGs of what each model sees: masks, keypoints, reconstructions.

Each figure is a grid with one row per example image (at most `max_rows`):
  beta-VAE: input | reconstruction
  MONet: input | reconstruction | mask of each slot | masked component of each slot
  Transporter: source | target with keypoints | reconstruction
  colour segmentation: input | one mask per colour range
  random projection: input
Keypoints are drawn as coloured dots, one colour per keypoint index.
"""

import colorsys
import os
from typing import List, Mapping, Optional

import numpy as np
from PIL import Image, ImageDraw


def _to_u8(x: np.ndarray) -> np.ndarray:
  x = np.asarray(x)
  if x.dtype == np.uint8:
    return x
  return (np.clip(x, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


def _rgb(x: np.ndarray) -> np.ndarray:
  """[H, W] or [H, W, 3] -> u8[H, W, 3]."""
  x = _to_u8(x)
  return np.repeat(x[..., None], 3, axis=-1) if x.ndim == 2 else x


def palette(n: int) -> List[tuple]:
  return [tuple(int(255 * c) for c in colorsys.hsv_to_rgb(i / max(n, 1), 0.9, 1.0)) for i in range(n)]


def grid(rows: List[List[np.ndarray]], scale: int = 2, pad: int = 2) -> np.ndarray:
  """Tiles of equal size -> one u8[H', W', 3] image, white padding."""
  tiles = [[np.kron(_rgb(t), np.ones((scale, scale, 1), np.uint8)) for t in row] for row in rows]
  h, w = tiles[0][0].shape[:2]
  ncols = max(len(r) for r in tiles)
  out = np.full((len(tiles) * (h + pad) + pad, ncols * (w + pad) + pad, 3), 255, np.uint8)
  for i, row in enumerate(tiles):
    for j, t in enumerate(row):
      out[pad + i * (h + pad):pad + i * (h + pad) + h, pad + j * (w + pad):pad + j * (w + pad) + w] = t
  return out


def draw_points(image: np.ndarray, points_px: np.ndarray, scale: int = 4,
                colours: Optional[List[tuple]] = None, radius: float = 2.5,
                cross: bool = False) -> np.ndarray:
  """Upscale u8[H, W, 3] by `scale` and draw (x, y) pixel points f[K, 2] on it."""
  img = Image.fromarray(_rgb(image)).resize(
      (image.shape[1] * scale, image.shape[0] * scale), Image.NEAREST)
  draw = ImageDraw.Draw(img)
  colours = colours or palette(len(points_px))
  for (x, y), c in zip(np.asarray(points_px, np.float64), colours):
    u, v = x * scale, y * scale
    if cross:
      draw.line([(u - radius * 2, v), (u + radius * 2, v)], fill=c, width=2)
      draw.line([(u, v - radius * 2), (u, v + radius * 2)], fill=c, width=2)
    else:
      draw.ellipse([u - radius, v - radius, u + radius, v + radius], fill=c, outline=(0, 0, 0))
  return np.asarray(img)


def vae_figure(out: Mapping[str, np.ndarray], max_rows: int = 8) -> np.ndarray:
  n = min(max_rows, len(out["images"]))
  return grid([[out["images"][i], out["reconstruction"][i]] for i in range(n)])


def monet_figure(out: Mapping[str, np.ndarray], max_rows: int = 8) -> np.ndarray:
  n = min(max_rows, len(out["images"]))
  rows = []
  for i in range(n):
    masks = out["masks"][i]  # [K, H, W]
    comps = out["components"][i] * masks[..., None]  # [K, H, W, 3]
    rows.append([out["images"][i], out["reconstruction"][i]] + list(masks) + list(comps))
  return grid(rows)


def transporter_figure(out: Mapping[str, np.ndarray], feature_size: int,
                       max_rows: int = 8, scale: int = 4) -> np.ndarray:
  from repmatters.representations import transporter  # pylint: disable=g-import-not-at-top
  n = min(max_rows, len(out["images"]))
  size = out["images"].shape[1]
  kp = np.asarray(transporter.keypoints_to_pixels(np.asarray(out["keypoints"]), size, feature_size))
  rows = []
  for i in range(n):
    up = lambda x: np.asarray(Image.fromarray(_rgb(x)).resize((size * scale, size * scale),
                                                               Image.NEAREST))
    rows.append([up(out["source"][i]), draw_points(out["images"][i], kp[i], scale),
                 up(out["reconstruction"][i])])
  return grid(rows, scale=1)


def colour_figure(out: Mapping[str, np.ndarray], max_rows: int = 8) -> np.ndarray:
  n = min(max_rows, len(out["images"]))
  return grid([[out["images"][i]] + list(out["colour_masks"][i]) for i in range(n)])


def figure(rep, out: Mapping[str, np.ndarray], max_rows: int = 8) -> np.ndarray:
  """The figure of `rep` (a Representation) from rep.outputs(...)."""
  out = {k: np.asarray(v) for k, v in out.items()}
  if rep.name.startswith("beta_vae"):
    return vae_figure(out, max_rows)
  if rep.name == "monet":
    return monet_figure(out, max_rows)
  if rep.name == "transporter":
    return transporter_figure(out, int(rep.config["feature_size"]), max_rows)
  if rep.name == "colour_segmentation":
    return colour_figure(out, max_rows)
  if "reconstruction" in out:  # a registered model with a decoder
    return vae_figure(out, max_rows)
  n = min(max_rows, len(out["images"]))
  return grid([[out["images"][i]] for i in range(n)])


def save_png(image: np.ndarray, path: str) -> str:
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  Image.fromarray(_rgb(image)).save(path)
  return path
