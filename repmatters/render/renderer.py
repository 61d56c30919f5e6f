"""`make_renderer`: pick a backend and build it."""

import functools
from typing import Sequence

import jax
import mujoco

from repmatters.render import raycast
from repmatters.render.jax_backend import JaxRenderer


@functools.lru_cache(maxsize=None)
def warp_available() -> bool:
  """True when warp-lang imports and a CUDA GPU is visible to both Warp and JAX."""
  try:
    import mujoco.mjx.warp as mjxw  # pylint: disable=g-import-not-at-top
    from mujoco.mjx._src import io as mjx_io  # pylint: disable=g-import-not-at-top
  except ImportError:
    return False
  if not mjxw.WARP_INSTALLED:
    return False
  try:
    return bool(mjx_io.has_cuda_gpu_device()) and jax.default_backend() == "gpu"
  except Exception:  # pylint: disable=broad-except
    return False


def make_renderer(mj_model: mujoco.MjModel, cameras: Sequence[str | int] = (0,),
                  height: int = 64, width: int = 64, shadows: bool = False,
                  backend: str = "auto", num_worlds: int | None = None,
                  geomgroup: Sequence[int] = raycast.DEFAULT_GEOMGROUP, **kwargs):
  """Builds a renderer: `frame = renderer(mjx_model, data)` for one env (vmap over envs).

  Args:
    mj_model: the MuJoCo model.
    cameras: camera names or ids, C of them.
    height, width: image size.
    shadows: hard shadows from castshadow lights.
    backend: "jax" (pure-JAX ray caster), "warp" (MuJoCo Warp's renderer; needs
      num_worlds, the exact vmapped batch size) or "auto" (warp when warp-lang imports,
      a CUDA GPU is present and num_worlds is given, else jax).
    num_worlds: batch size for the warp backend's render context.
    geomgroup: 6 flags, visible geom groups (default 0-2, like MuJoCo's viewer).
    **kwargs: options of the jax backend (layout, background); ignored by warp.

  Returns:
    A JaxRenderer or WarpRenderer. Both have `__call__(mjx_model, data) -> Frame` and
    `render(mjx_model, data) -> (Frame, data)`; with warp, carry the returned data on.
  """
  if backend == "auto":
    backend = "warp" if (num_worlds is not None and warp_available()) else "jax"
  if backend == "jax":
    return JaxRenderer(mj_model, cameras, height, width, shadows, geomgroup=geomgroup,
                       **kwargs)
  if backend == "warp":
    from repmatters.render.warp_backend import WarpRenderer  # pylint: disable=g-import-not-at-top
    return WarpRenderer(mj_model, cameras, height, width, shadows,
                        num_worlds=1 if num_worlds is None else num_worlds,
                        geomgroup=geomgroup)
  raise ValueError(f"unknown backend {backend!r}: use 'auto', 'jax' or 'warp'")
