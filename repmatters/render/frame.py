"""The renderer's output pytree."""

import jax
from flax import struct


@struct.dataclass
class Frame:
  """One env's images from C cameras (vmap adds leading batch axes).

  rgb:          uint8[C, H, W, 3].
  depth:        float32[C, H, W] distance along the pixel ray in metres, 0 where the
                ray hits nothing.
  segmentation: int32[C, H, W] MuJoCo geom id of the visible surface, -1 for background.
  """
  rgb: jax.Array
  depth: jax.Array
  segmentation: jax.Array
