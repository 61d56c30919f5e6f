"""Representation models of the paper behind one interface (see `interface`).

  from repmatters import representations
  rep = representations.make("monet", size="full")
  params = rep.init(rng, sample_images)          # u8[B, H, W, 3]
  z = rep.encode(params, images)                 # -> f32[B, rep.dim]
  loss, metrics = rep.loss(params, batch, rng)

Names: beta_vae_entangled, beta_vae_disentangled, monet, transporter,
colour_segmentation, random_projection (aliases in `ALIASES`).
"""

import dataclasses

from repmatters.representations import beta_vae
from repmatters.representations import colour_segmentation
from repmatters.representations import interface
from repmatters.representations import monet
from repmatters.representations import random_projection
from repmatters.representations import ranges
from repmatters.representations import transporter
from repmatters.representations.interface import BatchSource, Representation, SIZES

NAMES = ("beta_vae_entangled", "beta_vae_disentangled", "monet", "transporter",
         "colour_segmentation", "random_projection")
ALIASES = {
    "vae": "beta_vae_entangled", "entangled_vae": "beta_vae_entangled",
    "vae_entangled": "beta_vae_entangled", "beta_vae": "beta_vae_entangled",
    "disentangled_vae": "beta_vae_disentangled", "vae_disentangled": "beta_vae_disentangled",
    "color_segmentation": "colour_segmentation", "colour": "colour_segmentation",
    "color": "colour_segmentation", "random": "random_projection",
}
# Models whose small / medium variants select dims of one trained full model.
DISENTANGLED = ("beta_vae_disentangled", "monet", "transporter", "colour_segmentation")


def canonical_name(name: str) -> str:
  key = name.lower().replace("-", "_")
  key = ALIASES.get(key, key)
  if key not in NAMES:
    raise ValueError(f"unknown representation {name!r}; names: {NAMES}, aliases: {sorted(ALIASES)}")
  return key


def make(name: str, size: str = "full", image_size: int = 128, **overrides) -> Representation:
  """The representation `name` at `size` ('small' | 'medium' | 'full').

  `overrides` are the model's hyper-parameters (e.g. beta=, filters=, learning_rate=);
  see each module's `make`.
  """
  name = canonical_name(name)
  interface.check_size(size)
  if name == "beta_vae_entangled":
    return beta_vae.make(size, entangled=True, image_size=image_size, **overrides)
  if name == "beta_vae_disentangled":
    return beta_vae.make(size, entangled=False, image_size=image_size, **overrides)
  if name == "monet":
    return monet.make(size, image_size=image_size, **overrides)
  if name == "transporter":
    return transporter.make(size, image_size=image_size, **overrides)
  if name == "colour_segmentation":
    return colour_segmentation.make(size, image_size=image_size, **overrides)
  return random_projection.make(size, image_size=image_size, **overrides)


_SIZE_BY_DIM = {0: "full", 2: "small", 16: "medium"}


def size_name(size) -> str:
  """'small' | 'medium' | 'full', also from the paper's embedding sizes 2 / 16 (0 or None: full).

  Another k in 1..15 means the first k dims of the medium selection (the selection is greedy
  round-robin over the cube factors, so its prefixes are the best k-dim subsets; the scheduling
  study's 4 / 8 dims): its model is the medium one.
  """
  if size is None:
    return "full"
  if isinstance(size, int):
    if size in _SIZE_BY_DIM:
      return _SIZE_BY_DIM[size]
    if 0 < size < interface.SIZE_DIMS["medium"]:
      return "medium"
    raise ValueError("representation size %d: use 2 (small), 16 (medium), 0 (full) or 1..15 "
                     "(a prefix of the medium selection)" % size)
  return interface.check_size(str(size))


def _prefix_dims(size):
  """k when `size` asks for a prefix of the medium selection, else None."""
  if isinstance(size, int) and size not in _SIZE_BY_DIM:
    return size
  return None


class FrozenRepresentation:
  """A loaded representation: delegates to the model, plus the dataset range of its embedding
  (`z_min`, `z_max`: f32[dim], None until `experiments/embedding_range.py` has written them)."""

  def __init__(self, rep: Representation, z_min=None, z_max=None):
    self.rep = rep
    self.z_min = z_min
    self.z_max = z_max

  def __getattr__(self, name):
    return getattr(self.rep, name)


def load(name: str, directory: str = "", size="full", image_size: int = 64):
  """(rep, params) of a frozen representation, as the agent consumes it.

  Trained models (VAEs, MONet, Transporter) come from the checkpoint that
  `experiments/train_representation.py` wrote in `directory` (small / medium dim selection
  applied). The untrained ones (colour segmentation, random projection) need no directory.
  `rep.z_min` / `rep.z_max` hold the embedding's dataset range when `directory` has one.
  """
  rep, params = _load_model(name, directory, size, image_size)
  bounds = ranges.load_range(directory, size_name(size))
  k = _prefix_dims(size)
  if k is not None:
    if rep.selection is None:
      raise ValueError("%s has no dimension selection: a %d-dim subset needs a disentangled "
                       "model (beta_vae_disentangled, monet, transporter)" % (name, k))
    rep = dataclasses.replace(rep, selection=tuple(rep.selection[:k]), dim=k)
    bounds = bounds and (bounds[0][:k], bounds[1][:k])
  return FrozenRepresentation(rep, *(bounds or (None, None))), params


def _load_model(name: str, directory: str, size, image_size: int):
  import numpy as np  # pylint: disable=import-outside-toplevel
  name = canonical_name(name)
  size = size_name(size)
  probe = make(name, size="full", image_size=image_size)
  if not probe.trainable:
    rep = make(name, size=size, image_size=image_size)
    sample = np.zeros((1, image_size, image_size, 3), np.uint8)
    return rep, rep.init(interface.rbg_key(0), sample)
  if not directory:
    raise ValueError("representation %r is trained: pass the directory of its checkpoint "
                     "(experiments/train_representation.py --workdir)" % name)
  from repmatters.representations import train  # pylint: disable=import-outside-toplevel
  rep, params = train.load_representation(directory, size)
  if canonical_name(rep.name) != name:
    raise ValueError("checkpoint in %s holds %r, not %r" % (directory, rep.name, name))
  return rep, params


__all__ = ["make", "load", "FrozenRepresentation", "ranges", "size_name", "canonical_name", "NAMES", "ALIASES", "DISENTANGLED", "SIZES",
           "Representation", "BatchSource"]
