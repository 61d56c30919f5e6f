"""Representation models of the paper behind one interface (see `interface`).

  from repmatters import representations
  rep = representations.make("monet", size="full")
  params = rep.init(rng, sample_images)          # u8[B, H, W, 3]
  z = rep.encode(params, images)                 # -> f32[B, rep.dim]
  loss, metrics = rep.loss(params, batch, rng)

Names: beta_vae_entangled, beta_vae_disentangled, monet, transporter,
colour_segmentation, random_projection (aliases in `ALIASES`), and your own models:
`register(name, factory)` (see `registry`: binaries also find them through
$REPMATTERS_REPRESENTATIONS or entry points).
"""

import dataclasses
from typing import Optional, Sequence

from repmatters.representations import beta_vae
from repmatters.representations import colour_segmentation
from repmatters.representations import interface
from repmatters.representations import monet
from repmatters.representations import random_projection
from repmatters.representations import ranges
from repmatters.representations import registry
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
  key = registry.normalise(name)
  key = ALIASES.get(key, key)
  if key in NAMES or registry.lookup(key) is not None:
    return key
  raise ValueError(
      f"unknown representation {name!r}; names: {names()}, aliases: {sorted(ALIASES)} "
      f"(a model of your own: representations.register(name, factory) in a module named in "
      f"${registry.ENV_VAR}, or an entry point in the group {registry.ENTRY_POINT_GROUP!r})")


def names() -> tuple:
  """The paper's models, then the registered ones (plugins loaded)."""
  registry.load_plugins()
  return NAMES + registry.names()


def register(name: str, factory=None, *, replace: bool = False):
  """Registers `factory(size, image_size=..., **overrides) -> Representation` as `name`.

  The factory's models must carry `name` (their `.name`) and the asked `size`; for small /
  medium, either a model of that size or, like the disentangled models here, the full model
  with `needs_selection=True` (train_representation.py then chooses the dims). Also a
  decorator: `@representations.register("edges")`.
  """
  key = registry.normalise(name)
  if key in NAMES or key in ALIASES:
    raise ValueError(f"{name!r} is a built-in representation name; choose another")
  if factory is None:
    return lambda f: registry.add(key, f, replace=replace)
  return registry.add(key, factory, replace=replace)


def selects_dims(name: str) -> bool:
  """Whether `name`'s small / medium variants are dims chosen from one trained full model."""
  return make(name, "small", image_size=32).needs_selection


def make(name: str, size: str = "full", image_size: int = 128, **overrides) -> Representation:
  """The representation `name` at `size` ('small' | 'medium' | 'full').

  `overrides` are the model's hyper-parameters (e.g. beta=, filters=, learning_rate=);
  see each module's `make`.
  """
  name = canonical_name(name)
  interface.check_size(size)
  if name not in NAMES:
    return _make_registered(name, size, image_size, overrides)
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


def is_trained(name: str) -> bool:
  """Whether `name` is loaded from a checkpoint (trained), not built untrained (colour
  segmentation, random projection, registered untrained models)."""
  return make(name, "full", image_size=DEFAULT_IMAGE_SIZE).trainable


def _make_registered(name: str, size: str, image_size: int, overrides) -> Representation:
  factory = registry.lookup(name)
  rep = factory(size, image_size=image_size, **overrides)
  where = "%s.%s" % (getattr(factory, "__module__", "?"), getattr(factory, "__qualname__", factory))
  if not isinstance(rep, Representation):
    raise TypeError(f"{where} returned {type(rep).__name__}, not a representations.Representation")
  if rep.name != name or rep.size != size:
    raise ValueError(f"{where} made name={rep.name!r}, size={rep.size!r} for "
                     f"make({name!r}, {size!r}): checkpoints are reloaded by these two")
  if rep.needs_selection and size == "full":
    raise ValueError(f"{where}: the full model cannot need a dimension selection")
  return rep


DEFAULT_IMAGE_SIZE = 64  # the agent's camera images; untrained models are built at it by default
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
  (`z_min`, `z_max`: f32[dim], None until `experiments/embedding_range.py` has written them);
  `obs_encode_defined`, set by `agents.inputs.load_representation`: obs -> (f32[dim],
  bool[dim]), or None."""

  def __init__(self, rep: Representation, z_min=None, z_max=None):
    self.rep = rep
    self.z_min = z_min
    self.z_max = z_max
    self.obs_encode_defined = None

  def __getattr__(self, name):
    return getattr(self.rep, name)


def load(name: str, directory: str = "", size="full", image_size: Optional[int] = None,
         dims: Optional[Sequence[int]] = None):
  """(rep, params) of a frozen representation, as the agent consumes it.

  Trained models (VAEs, MONet, Transporter) come from the checkpoint that
  `experiments/train_representation.py` wrote in `directory` (small / medium dim selection
  applied); `image_size`, when given, must be the one it was trained at (ValueError naming both
  otherwise). The untrained ones (colour segmentation, random projection) need no directory and
  are built at `image_size` (default 64).
  `dims` (indices into the full embedding, in the order wanted) picks those dims of the full
  model instead of a size's selection; `size` must then be full.
  `rep.z_min` / `rep.z_max` hold the embedding's dataset range when `directory` has one (for
  `dims`: a full range, or the small / medium ranges of selections that hold every dim).
  """
  if dims is not None:
    return _load_dims(name, directory, size, image_size, dims)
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


def _load_dims(name: str, directory: str, size, image_size: Optional[int], dims):
  dims = tuple(int(d) for d in dims)
  if size_name(size) != "full":
    raise ValueError("dims %s pick from the full embedding: leave the size out (got %r)"
                     % (list(dims), size))
  if not dims or len(set(dims)) != len(dims):
    raise ValueError("dims must be distinct indices into the full embedding, got %s" % list(dims))
  rep, params = _load_model(name, directory, "full", image_size)
  rep = rep.with_selection(dims)   # (ValueError for dims past the full embedding)
  bounds = _bounds_of_dims(rep.name, directory, dims)
  return FrozenRepresentation(rep, *(bounds or (None, None))), params


def _bounds_of_dims(name: str, directory: str, dims):
  """(z_min, z_max) of full-embedding `dims`, from range_full.json or from the small / medium
  ranges of the selections that hold them; None when some dim has no range."""
  import numpy as np  # pylint: disable=import-outside-toplevel
  full = ranges.load_range(directory, "full")
  if full is not None:
    return full[0][list(dims)], full[1][list(dims)]
  low, high = {}, {}
  saved = {size: ranges.load_range(directory, size) for size in ("small", "medium")}
  saved = {size: bounds for size, bounds in saved.items() if bounds is not None}
  selections = _selections_of(name, directory, tuple(saved)) if saved else {}
  for size, bounds in saved.items():
    for j, d in enumerate(selections.get(size) or ()):
      low[d], high[d] = bounds[0][j], bounds[1][j]
  if any(d not in low for d in dims):
    return None
  return (np.asarray([low[d] for d in dims], np.float32),
          np.asarray([high[d] for d in dims], np.float32))


def _selections_of(name: str, directory: str, sizes) -> dict:
  """{size: the dims of the full embedding that `size` of the model in `directory` encodes, or
  None} (a trained model's checkpoint meta is read once)."""
  if is_trained(name):
    from repmatters.representations import train  # pylint: disable=import-outside-toplevel
    selection = train.load_meta(directory).get("selection", {})
    return {size: selection.get(size) for size in sizes}
  out = {}
  for size in sizes:
    rep = make(name, size, image_size=DEFAULT_IMAGE_SIZE)
    whole = rep.selection is None and rep.dim == rep.full_dim   # the size is the whole embedding
    out[size] = tuple(range(rep.full_dim)) if whole else rep.selection
  return out


def _load_model(name: str, directory: str, size, image_size: Optional[int] = None):
  import numpy as np  # pylint: disable=import-outside-toplevel
  name = canonical_name(name)
  size = size_name(size)
  built_size = DEFAULT_IMAGE_SIZE if image_size is None else int(image_size)
  if not is_trained(name):
    image_size = built_size
    rep = make(name, size=size, image_size=image_size)
    sample = np.zeros((1, image_size, image_size, 3), np.uint8)
    return rep, rep.init(interface.rbg_key(0), sample)
  if not directory:
    raise ValueError("representation %r is trained: pass the directory of its checkpoint "
                     "(experiments/train_representation.py --workdir)" % name)
  from repmatters.representations import train  # pylint: disable=import-outside-toplevel
  rep, params = train.load_representation(directory, size, image_size=image_size)
  if canonical_name(rep.name) != name:
    raise ValueError("checkpoint in %s holds %r, not %r" % (directory, rep.name, name))
  return rep, params


__all__ = ["make", "load", "register", "names", "selects_dims", "registry", "FrozenRepresentation", "ranges", "size_name", "canonical_name", "NAMES", "ALIASES", "DISENTANGLED", "SIZES",
           "Representation", "BatchSource"]
