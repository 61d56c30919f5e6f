"""Batch sources for training and evaluation: the dataset, or the synthetic squares.

The dataset side is `repmatters.data.representation_source` (frames rendered on
demand from stored simulator states), an `interface.BatchSource` (see there for
the keys). Without a dataset directory the synthetic moving-squares source is used.
"""

from typing import Optional

from repmatters.representations import interface
from repmatters.representations import synthetic


def make_source(dataset_dir: Optional[str], *, image_size: int, batch_size: int, pairs: bool,
                seed: int, camera: str = "front_left", split: str = "train", **kwargs
                ) -> interface.BatchSource:
  """A BatchSource of `batch_size` frames (or frame pairs) of one camera; `kwargs` go to the
  dataset's source (e.g. factor_sampling=, segmentation=)."""
  if not dataset_dir:
    if kwargs:
      raise ValueError("options %s need a dataset_dir" % sorted(kwargs))
    # Different default seeds per split keep evaluation frames apart from training ones.
    offset = {"train": 0, "eval": 1_000_003, "test": 2_000_003}.get(split, 3_000_017)
    return synthetic.MovingSquares(image_size=image_size, batch_size=batch_size, pairs=pairs,
                                   seed=seed + offset)
  # Imported here: repmatters.data imports the simulator and renderer, which a
  # synthetic-source run never needs.
  from repmatters import data  # pylint: disable=g-import-not-at-top
  return data.representation_source(dataset_dir, camera=camera, image_size=image_size,
                                    batch_size=batch_size, pairs=pairs, seed=seed, split=split,
                                    **kwargs)
