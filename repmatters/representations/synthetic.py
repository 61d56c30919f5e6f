"""An in-memory synthetic batch source: coloured squares moving on a shaded floor.

Rendered-like stand-in for the dataset in CPU tests and smoke runs: a floor with
a soft vertical gradient and a darker border (a basket rim), and a green, a
yellow and a blue square (drawn in that z-order, blue at the back) at random
positions. Yields the `interface.BatchSource` dicts: 'images', 'factors' (each
square's centre x / W and y / H), 'segmentation' (0 floor, 1 green, 2 yellow,
3 blue, occlusion respected), 'object_centres' (pixels) and 'object_visible';
with `pairs=True` a 'source' and 'target' frame of one "episode" (some squares
moved between them) instead of 'images', the other keys describing the target.
"""

from typing import Dict, Iterator, Optional

import numpy as np

COLOURS = {"green": (40, 170, 60), "yellow": (225, 200, 30), "blue": (40, 80, 215)}
OBJECTS = ("green", "yellow", "blue")
FACTOR_NAMES = tuple(f"{o}_{a}" for o in OBJECTS for a in "xy")


def floor(image_size: int) -> np.ndarray:
  """u8[H, W, 3] background."""
  y = np.linspace(0.0, 1.0, image_size)[:, None, None]
  base = (150.0 + 40.0 * y) * np.ones((image_size, image_size, 3)) * np.array([1.0, 0.97, 0.92])
  rim = max(1, image_size // 16)
  base[:rim] *= 0.6
  base[-rim:] *= 0.6
  base[:, :rim] *= 0.6
  base[:, -rim:] *= 0.6
  return base.astype(np.uint8)


def render(centres: np.ndarray, image_size: int, square: int):
  """centres f32[N, 3, 2] pixel (x, y) -> images u8[N, H, W, 3], segmentation i32[N, H, W]."""
  n = centres.shape[0]
  images = np.broadcast_to(floor(image_size), (n, image_size, image_size, 3)).copy()
  seg = np.zeros((n, image_size, image_size), np.int32)
  pix = np.arange(image_size) + 0.5
  half = square / 2.0
  for k in reversed(range(len(OBJECTS))):  # blue first, green on top
    inx = np.abs(pix[None, :] - centres[:, k, 0:1]) < half  # [N, W]
    iny = np.abs(pix[None, :] - centres[:, k, 1:2]) < half  # [N, H]
    m = iny[:, :, None] & inx[:, None, :]
    images[m] = COLOURS[OBJECTS[k]]
    seg[m] = k + 1
  return images, seg


class MovingSquares:
  """Infinite iterator of synthetic batches (see module docstring)."""

  factor_names = FACTOR_NAMES
  object_names = OBJECTS

  def __init__(self, image_size: int = 32, batch_size: int = 8, pairs: bool = False,
               seed: int = 0, square: Optional[int] = None, move_prob: float = 0.7,
               move_scale: float = 0.25):
    self.image_size = image_size
    self.batch_size = batch_size
    self.pairs = pairs
    self.square = square or max(3, image_size // 6)
    self.move_prob = move_prob
    self.move_scale = move_scale
    self._rng = np.random.RandomState(seed)

  def _positions(self, n: int) -> np.ndarray:
    lo = self.square / 2.0 + max(1, self.image_size // 16)
    hi = self.image_size - lo
    return self._rng.uniform(lo, hi, (n, len(OBJECTS), 2)).astype(np.float32)

  def _describe(self, centres: np.ndarray) -> Dict[str, np.ndarray]:
    images, seg = render(centres, self.image_size, self.square)
    visible = np.stack([(seg == k + 1).any(axis=(1, 2)) for k in range(len(OBJECTS))], axis=1)
    return {"images": images, "segmentation": seg,
            "factors": (centres / self.image_size).reshape(len(centres), -1).astype(np.float32),
            "object_centres": centres, "object_visible": visible}

  def sample(self, batch_size: Optional[int] = None) -> Dict[str, np.ndarray]:
    n = batch_size or self.batch_size
    centres = self._positions(n)
    if not self.pairs:
      return self._describe(centres)
    moved = self._rng.rand(n, len(OBJECTS), 1) < self.move_prob
    step = self._rng.normal(0.0, self.move_scale * self.image_size, centres.shape)
    lo = self.square / 2.0 + max(1, self.image_size // 16)
    target = np.clip(centres + moved * step, lo, self.image_size - lo).astype(np.float32)
    out = self._describe(target)
    out["target"] = out.pop("images")
    out["source"], _ = render(centres, self.image_size, self.square)
    return out

  def __iter__(self) -> Iterator[Dict[str, np.ndarray]]:
    return self

  def __next__(self) -> Dict[str, np.ndarray]:
    return self.sample()
