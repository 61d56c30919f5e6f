"""Pure-JAX renderer: a dense ray caster over the MJX geoms (any device, jit/vmap-able)."""

from typing import Sequence, Tuple

import jax.numpy as jnp
import mujoco

from repmatters.render import camera
from repmatters.render import raycast
from repmatters.render import shading
from repmatters.render.frame import Frame


class JaxRenderer:
  """Renders C cameras of one env: `frame = renderer(mjx_model, data)`.

  Pure function of (mjx_model, data); vmap it over envs. Works with MJX data of
  either implementation (jax or warp): it reads geom/camera poses, body poses (for
  lights) and the model's colours, sizes, fovy and light parameters.
  """

  backend = "jax"

  def __init__(self, mj_model: mujoco.MjModel, cameras: Sequence[str | int] = (0,),
               height: int = 64, width: int = 64, shadows: bool = False,
               layout: str = "dense",
               geomgroup: Sequence[int] = raycast.DEFAULT_GEOMGROUP,
               background: Tuple[float, float, float] = (0.0, 0.0, 0.0)):
    """Builds the static parts.

    Args:
      mj_model: the MuJoCo model (static: which geoms are visible, light types).
      cameras: camera names or ids.
      height, width: image size in pixels.
      shadows: hard shadows from castshadow lights (one extra ray per light).
      layout: "dense" (geoms of a type vectorised on an axis) or "unrolled" (a running
        minimum over geoms); same result, different XLA kernels.
      geomgroup: 6 flags, visible geom groups (MuJoCo's default visual: 0, 1, 2).
      background: rgb in [0, 1] of pixels that hit nothing.
    """
    self.mj_model = mj_model
    self.cam_ids = camera.camera_ids(mj_model, cameras)
    self.height, self.width = int(height), int(width)
    self.shadows = bool(shadows)
    self.layout = layout
    self.geoms = raycast.visible_geoms(mj_model, geomgroup)
    self.background = tuple(float(x) for x in background)

  @property
  def num_cameras(self) -> int:
    return int(self.cam_ids.size)

  def cast(self, mjx_model, data):
    """Primary rays only: (t f[C, P], k int32[C, P], scene, directions)."""
    ids = self.geoms.ids
    cam_pos = data.cam_xpos[self.cam_ids]  # [C, 3]
    cam_mat = data.cam_xmat[self.cam_ids].reshape(-1, 3, 3)  # [C, 3, 3]
    dirs = camera.pixel_directions(mjx_model.cam_fovy[self.cam_ids], self.height,
                                   self.width)  # [C, P, 3]
    rot, pos = raycast.camera_frames(cam_pos, cam_mat, data.geom_xpos[ids],
                                     data.geom_xmat[ids].reshape(-1, 3, 3))
    scene = raycast.Scene(rot=rot, pos=pos, size=mjx_model.geom_size[ids])
    d = raycast._unstack(dirs)
    t, k = raycast.cast(self.geoms, scene, None, d, layout=self.layout)
    return t, k, scene, d, (cam_pos, cam_mat)

  def __call__(self, mjx_model, data) -> Frame:
    t, k, scene, d, (cam_pos, cam_mat) = self.cast(mjx_model, data)
    normal = raycast.surface_normal(self.geoms, scene, t, k, d)
    lpos, ldir = camera.light_poses(self.mj_model, mjx_model, data)  # [L, 3]
    lpos_c = jnp.einsum("cji,clj->cli", cam_mat, lpos[None] - cam_pos[:, None],
                        precision=raycast.HIGHEST)
    ldir_c = jnp.einsum("cji,lj->cli", cam_mat, ldir, precision=raycast.HIGHEST)
    rgb = shading.shade(self.mj_model, mjx_model, self.geoms, scene, lpos_c, ldir_c, t, k,
                        d, normal, self.shadows, self.layout, self.background)
    c, h, w = self.num_cameras, self.height, self.width
    rgb = jnp.round(rgb * 255.0).astype(jnp.uint8).reshape(c, h, w, 3)
    hit = k >= 0
    depth = jnp.where(hit, t, 0.0).astype(jnp.float32).reshape(c, h, w)
    seg = jnp.where(hit, jnp.asarray(self.geoms.ids)[jnp.maximum(k, 0)], -1)
    return Frame(rgb=rgb, depth=depth, segmentation=seg.astype(jnp.int32).reshape(c, h, w))

  def render(self, mjx_model, data):
    """(frame, data); data is returned unchanged (same signature as the Warp renderer)."""
    return self(mjx_model, data), data
