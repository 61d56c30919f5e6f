"""The shared interface of every representation model, and the batch protocol.

A `Representation` bundles pure functions of a params pytree:

  params = rep.init(rng, sample_images)          # sample_images: u8[B, H, W, 3]
  z = rep.encode(params, images)                 # u8[B, H, W, 3] -> f32[B, rep.dim]
  loss, metrics = rep.loss(params, batch, rng)   # scalar, dict of scalars
  out = rep.outputs(params, batch, rng)          # arrays for figures / evaluation

Batches (what a `BatchSource` yields, see `BatchSource`):
  single frames: {'images': u8[B, H, W, 3], 'factors': f32[B, F], ...}
  frame pairs (Transporter): {'source': u8[B, H, W, 3], 'target': u8[B, H, W, 3], ...}

Sizes. `full` is the whole embedding of the model. For models whose dimensions
are interpretable (disentangled: beta_vae_disentangled, monet, transporter) the
`small` (2-d) and `medium` (16-d) variants use the full trained model and a
subset of its dimensions (`selection`), chosen after training by measured
relevance to the green and yellow cubes (`metrics.select_dimensions`). Entangled
models (beta_vae_entangled, random_projection) are a separate model per size.
"""

import dataclasses
from typing import Any, Callable, Dict, Iterator, Mapping, Optional, Protocol, Sequence, Tuple

import jax
import jax.numpy as jnp
import optax

Params = Any
Batch = Mapping[str, jax.Array]
Metrics = Dict[str, jax.Array]

SIZES = ("small", "medium", "full")
SIZE_DIMS = {"small": 2, "medium": 16}


class BatchSource(Protocol):
  """What the trainer and evaluator consume (repmatters.data or `synthetic`).

  An iterator of dicts of numpy/jax arrays. Keys:
    'images' u8[B, H, W, 3] (single frames) or 'source' / 'target' u8[B, H, W, 3]
      (pairs of frames from one episode);
    'factors' f32[B, F] ground-truth factors of 'images' (or of 'source' for pairs),
      named by `factor_names`;
    optional 'segmentation' i32[B, H, W]: 0 background, i > 0 the i-th object;
    optional 'object_centres' f32[B, N, 2]: projected object centres in pixels,
      (x, y), continuous coordinates with pixel (row i, col j) centred at
      (j + 0.5, i + 0.5); 'object_visible' bool[B, N].
  Optional attribute `object_names` (one per object of 'object_centres').
  """
  factor_names: Sequence[str]

  def __iter__(self) -> Iterator[Dict[str, Any]]:
    ...

  def __next__(self) -> Dict[str, Any]:
    ...


def rbg_key(rng) -> jax.Array:
  """A typed 'rbg' PRNG key derived (without hashing) from any key or seed.

  Models draw their initial weights and noise from 'rbg' keys: XLA's
  RngBitGenerator compiles in about a second on CPU, while threefry under the
  project's `--xla_cpu_use_fusion_emitters=false` flag takes ~5 s per call
  (a MONet init: minutes). Accepts None (seed 0), an int seed, a raw uint32
  key (threefry uint32[2] or rbg uint32[4]) or a typed key.
  """
  if rng is None:
    rng = 0
  if isinstance(rng, int):
    data = jnp.asarray([0, rng & 0xFFFFFFFF], jnp.uint32)
  elif jnp.issubdtype(jnp.asarray(rng).dtype, jax.dtypes.prng_key):
    if jax.random.key_impl(rng) == jax.random.key_impl(jax.random.key(0, impl="rbg")):
      return rng
    data = jax.random.key_data(rng).reshape(-1).astype(jnp.uint32)
  else:
    data = jnp.asarray(rng).reshape(-1).astype(jnp.uint32)
  data = jnp.concatenate([data, data ^ jnp.uint32(0x9E3779B9)])[:4]
  if data.shape[0] < 4:
    data = jnp.concatenate([data, jnp.zeros(4 - data.shape[0], jnp.uint32)])
  return jax.random.wrap_key_data(data, impl="rbg")


def to_float(images: jax.Array) -> jax.Array:
  """u8[..., 3] -> f32[..., 3] in [0, 1] (floats pass through unchanged)."""
  if jnp.issubdtype(images.dtype, jnp.integer):
    return images.astype(jnp.float32) / 255.0
  return images.astype(jnp.float32)


def check_size(size: str) -> str:
  if size not in SIZES:
    raise ValueError(f"size must be one of {SIZES}, got {size!r}")
  return size


@dataclasses.dataclass(frozen=True)
class Representation:
  """A representation model: pure functions of a params pytree.

  Attributes:
    name: canonical model name.
    size: 'small' | 'medium' | 'full'.
    dim: embedding size returned by `encode`.
    full_dim: embedding size of the underlying model (`encode_full`).
    trainable: whether `loss` has parameters to train.
    paired: whether `loss` takes {'source', 'target'} batches.
    image_size: the image side the model was configured for.
    config: hyper-parameters (json-able).
    selection: indices into the full embedding used by `encode`, or None.
    needs_selection: True when `encode` needs a selection (small / medium of a
      disentangled model); set it with `with_selection`.
    dim_names: a name per full embedding dimension.
    defined_fn: (params, u8[B, H, W, 3]) -> bool[B, full_dim], False where a dimension has no
      value on a frame (colour segmentation: its colour's mask is empty, and the statistic reads
      0); None for models whose every dimension is defined on every frame.
  """
  name: str
  size: str
  dim: int
  full_dim: int
  trainable: bool
  paired: bool
  image_size: int
  config: Mapping[str, Any]
  init_fn: Callable[[jax.Array, jax.Array], Params]
  encode_fn: Callable[[Params, jax.Array], jax.Array]
  loss_fn: Callable[[Params, Batch, jax.Array], Tuple[jax.Array, Metrics]]
  outputs_fn: Callable[[Params, Batch, jax.Array], Dict[str, jax.Array]]
  optimizer_fn: Callable[[], optax.GradientTransformation]
  dim_names: Tuple[str, ...]
  selection: Optional[Tuple[int, ...]] = None
  needs_selection: bool = False
  defined_fn: Optional[Callable[[Params, jax.Array], jax.Array]] = None

  def __post_init__(self):
    object.__setattr__(self, "_init_jit", jax.jit(self.init_fn))
    object.__setattr__(self, "_encode_full_jit", jax.jit(self.encode_fn))
    object.__setattr__(self, "_outputs_jit", jax.jit(self.outputs_fn))
    if self.selection is not None:
      idx = jnp.asarray(self.selection, jnp.int32)
      object.__setattr__(self, "_encode_jit",
                         jax.jit(lambda p, x: self.encode_fn(p, x)[:, idx]))
    else:
      object.__setattr__(self, "_encode_jit", self._encode_full_jit)
    object.__setattr__(self, "_defined_jit", jax.jit(self._defined))
    object.__setattr__(self, "_encode_defined_jit", jax.jit(self._encode_defined))

  def init(self, rng: jax.Array, sample_images: jax.Array) -> Params:
    """Parameters for images like `sample_images` (u8[B, H, W, 3]) (jitted)."""
    return self._init_jit(rbg_key(rng), sample_images)

  def _require_selection(self):
    if self.needs_selection and self.selection is None:
      raise ValueError(
          f"{self.name}/{self.size} uses a subset of the full embedding: call "
          "rep.with_selection(dims) (train.load_representation does it) or "
          "use encode_full")

  def encode(self, params: Params, images: jax.Array) -> jax.Array:
    """u8[B, H, W, 3] -> f32[B, dim] (jitted)."""
    self._require_selection()
    return self._encode_jit(params, images)

  def encode_full(self, params: Params, images: jax.Array) -> jax.Array:
    """u8[B, H, W, 3] -> f32[B, full_dim] (jitted)."""
    return self._encode_full_jit(params, images)

  def _defined(self, params: Params, images: jax.Array) -> jax.Array:
    if self.defined_fn is None:
      return jnp.ones((images.shape[0], self.dim), bool)
    full = self.defined_fn(params, images)  # [B, full_dim]
    if self.selection is None:
      return full
    return full[:, jnp.asarray(self.selection, jnp.int32)]

  def _encode_defined(self, params: Params, images: jax.Array):
    return self._encode_jit(params, images), self._defined(params, images)

  def defined(self, params: Params, images: jax.Array) -> jax.Array:
    """u8[B, H, W, 3] -> bool[B, dim]: whether each `encode` dimension has a value on each frame
    (all True for a model without `defined_fn`) (jitted)."""
    return self._defined_jit(params, images)

  def encode_defined(self, params: Params, images: jax.Array) -> Tuple[jax.Array, jax.Array]:
    """u8[B, H, W, 3] -> (f32[B, dim], bool[B, dim]): `encode` and `defined` in one jitted
    program. (Whether work the two share is done once is XLA's call: for colour segmentation
    on CPU the program's flops are the sum of the two, as fusion recomputes the cheap masks.)"""
    self._require_selection()
    return self._encode_defined_jit(params, images)

  @property
  def marks_undefined(self) -> bool:
    """Whether some dimension can lack a value on a frame (the model has a `defined_fn`)."""
    return self.defined_fn is not None

  def loss(self, params: Params, batch: Batch, rng: jax.Array) -> Tuple[jax.Array, Metrics]:
    return self.loss_fn(params, batch, rng)

  def outputs(self, params: Params, batch: Batch, rng: jax.Array) -> Dict[str, jax.Array]:
    """Intermediate arrays (reconstructions, masks, keypoints) for figures (jitted: MONet op by
    op took 4.4 s per 16 frames on CPU against 2.5 s jitted, and did not finish its H100
    evaluation in the 45 s its call had left)."""
    return self._outputs_jit(params, batch, rng)

  def optimizer(self) -> optax.GradientTransformation:
    return self.optimizer_fn()

  def with_selection(self, dims: Sequence[int]) -> "Representation":
    """The same model whose `encode` returns only `dims` of the full embedding."""
    dims = tuple(int(d) for d in dims)
    if any(d < 0 or d >= self.full_dim for d in dims):
      raise ValueError(f"selection {dims} out of range for full_dim {self.full_dim}")
    if self.size in SIZE_DIMS and len(dims) != SIZE_DIMS[self.size]:
      raise ValueError(f"size {self.size} needs {SIZE_DIMS[self.size]} dims, got {len(dims)}")
    return dataclasses.replace(self, selection=dims, dim=len(dims))

  @property
  def selected_names(self) -> Tuple[str, ...]:
    if self.selection is None:
      return self.dim_names
    return tuple(self.dim_names[i] for i in self.selection)


def untrainable_loss(params: Params, batch: Batch, rng: jax.Array) -> Tuple[jax.Array, Metrics]:
  """Loss of a model without training: zero."""
  del params, batch, rng
  return jnp.zeros((), jnp.float32), {}


def batch_images(batch: Batch) -> jax.Array:
  """The single-frame images of a batch ('images', else 'target' of a pair)."""
  if "images" in batch:
    return batch["images"]
  return batch["target"]
