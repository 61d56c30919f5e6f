"""Batch sources for training and evaluation: the dataset, or the synthetic squares.

The dataset side (repmatters.data, rendered on demand from stored simulator
states) is reached through one hook, `repmatters.data.representation_source(
dataset_dir, camera=, image_size=, batch_size=, pairs=, seed=, split=)`, which
must return an `interface.BatchSource` (see there for the keys). Without a
dataset directory the synthetic moving-squares source is used.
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
  try:
    from repmatters import data  # pylint: disable=g-import-not-at-top
  except ImportError as e:
    raise ImportError("--dataset_dir needs the repmatters.data package") from e
  hook = getattr(data, "representation_source", None)
  if hook is None:
    raise NotImplementedError(
        "repmatters.data has no representation_source(dataset_dir, camera=, image_size=, "
        "batch_size=, pairs=, seed=, split=) returning a representations.BatchSource")
  return hook(dataset_dir, camera=camera, image_size=image_size, batch_size=batch_size,
              pairs=pairs, seed=seed, split=split, **kwargs)
