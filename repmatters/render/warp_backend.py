"""MuJoCo Warp's batch renderer behind the same API (`mjx.refit_bvh` + `mjx.render`).

The render context is made for a fixed number of worlds, so the renderer must be
called under `jax.vmap` over exactly `num_worlds` envs (or unbatched when
num_worlds == 1). Each call refits the BVH and renders; `render` returns the Data
that `mjx.render` returns, and callers must carry that Data forward (it holds the
token that orders refit -> render; a stale token gives stale frames).

Data of MJX's JAX implementation, or a `Poses`, is accepted too: its geom, camera and
light poses are copied into a small MJX-Warp Data per call (and returned as given).
From mujoco-mjx 4.1 on, MuJoCo Warp keeps geom orientations as quaternions
(`_impl.geom_xquat`, public `geom_xmat` derived from them) and its BVH and renderer read
only those, so the quaternions are made from `geom_xmat` here too.
Warp's depth is planar (along the optical axis); it is converted to distance along
the pixel ray to match the JAX renderer. Specular highlights are off and occluded
lights contribute nothing, as in the JAX renderer.
"""

from typing import Sequence

import jax
import jax.numpy as jnp
import mujoco
from mujoco import mjx
import numpy as np

from repmatters.render import camera
from repmatters.render import raycast
from repmatters.render.frame import Frame


def _is_warp(x) -> bool:
  return getattr(x, "impl", None) == mjx.Impl.WARP


def mat_to_quat(mat: jax.Array) -> jax.Array:
  """Unit quaternions (w, x, y, z, MuJoCo's order) of rotation matrices f[..., 3, 3].

  Shepperd's method: of the four ways to recover the quaternion, each matrix uses the
  one whose divisor is largest, so it stays accurate for any rotation.
  """
  m = jnp.asarray(mat)
  m00, m01, m02 = m[..., 0, 0], m[..., 0, 1], m[..., 0, 2]
  m10, m11, m12 = m[..., 1, 0], m[..., 1, 1], m[..., 1, 2]
  m20, m21, m22 = m[..., 2, 0], m[..., 2, 1], m[..., 2, 2]
  diag = jnp.stack([m00 + m11 + m22, m00 - m11 - m22, m11 - m00 - m22, m22 - m00 - m11], -1)
  s = 2.0 * jnp.sqrt(jnp.maximum(1.0 + diag, 1e-12))  # 4 * the largest component
  cands = jnp.stack([
      jnp.stack([s[..., 0] / 4, (m21 - m12) / s[..., 0], (m02 - m20) / s[..., 0],
                 (m10 - m01) / s[..., 0]], -1),
      jnp.stack([(m21 - m12) / s[..., 1], s[..., 1] / 4, (m01 + m10) / s[..., 1],
                 (m02 + m20) / s[..., 1]], -1),
      jnp.stack([(m02 - m20) / s[..., 2], (m01 + m10) / s[..., 2], s[..., 2] / 4,
                 (m12 + m21) / s[..., 2]], -1),
      jnp.stack([(m10 - m01) / s[..., 3], (m02 + m20) / s[..., 3], (m12 + m21) / s[..., 3],
                 s[..., 3] / 4], -1),
  ], -2)  # [..., 4 ways, 4]
  q = jnp.take_along_axis(cands, jnp.argmax(diag, -1)[..., None, None], axis=-2)[..., 0, :]
  q = q * jnp.where(q[..., :1] < 0, -1.0, 1.0)  # w >= 0
  return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


class WarpRenderer:
  """`frame, data = renderer.render(mjx_model, data)` per env, vmapped over num_worlds."""

  backend = "warp"

  def __init__(self, mj_model: mujoco.MjModel, cameras: Sequence[str | int] = (0,),
               height: int = 64, width: int = 64, shadows: bool = False,
               num_worlds: int = 1,
               geomgroup: Sequence[int] = raycast.DEFAULT_GEOMGROUP):
    import warp as wp  # pylint: disable=g-import-not-at-top
    wp.config.quiet = True
    self.mj_model = mj_model
    self.cam_ids = camera.camera_ids(mj_model, cameras)
    self.height, self.width = int(height), int(width)
    self.shadows = bool(shadows)
    self.num_worlds = int(num_worlds)
    self.geoms = raycast.visible_geoms(mj_model, geomgroup)
    groups = [g for g in range(6) if geomgroup[g]]
    self._rc = mjx.create_render_context(
        mj_model, nworld=self.num_worlds, cam_res=(self.width, self.height),
        render_rgb=True, render_depth=True, render_seg=True, use_textures=False,
        use_shadows=self.shadows, enabled_geom_groups=groups,
        cam_active=[int(c) for c in self.cam_ids], shadow_light_fraction=0.0,
        enable_specular=False)
    self._rgb_adr = [int(a) for a in self._rc.rgb_adr.numpy()]
    self._depth_adr = [int(a) for a in self._rc.depth_adr.numpy()]
    self._seg_adr = [int(a) for a in self._rc.seg_adr.numpy()]
    # cos of each pixel ray to the optical axis: planar depth -> ray distance
    self._cos = -camera.pixel_directions(mj_model.cam_fovy[self.cam_ids], self.height,
                                         self.width, xnp=np)[..., 2]  # [C, P]
    self._mx = mjx.put_model(mj_model, impl="warp")
    # made eagerly: a Data created while tracing would leak tracers into later calls
    self._template = mjx.make_data(mj_model, impl="warp", naconmax=1, njmax=1)

  @property
  def num_cameras(self) -> int:
    return int(self.cam_ids.size)

  def _warp_data(self, mjx_model, data):
    """A Warp Data carrying `data`'s poses (for Data of the JAX implementation)."""
    lpos, ldir = camera.light_poses(self.mj_model, mjx_model, data)
    d = self._template.replace(geom_xpos=data.geom_xpos, geom_xmat=data.geom_xmat,
                               cam_xpos=data.cam_xpos, cam_xmat=data.cam_xmat)
    impl = {"_impl.light_xpos": lpos, "_impl.light_xdir": ldir}
    if hasattr(d._impl, "geom_xquat"):  # pylint: disable=protected-access
      # mujoco-mjx >= 4.1: the BVH and renderer read these, not geom_xmat
      impl["_impl.geom_xquat"] = mat_to_quat(data.geom_xmat).astype(jnp.float32)
    return d.tree_replace(impl)

  def render(self, mjx_model, data):
    """Renders; returns (Frame, data), data carrying mjx.render's token (warp Data)."""
    warp_data = _is_warp(data)
    mx = mjx_model if _is_warp(mjx_model) else self._mx
    d = data if warp_data else self._warp_data(mjx_model, data)
    ctx = self._rc.pytree()
    d = mjx.refit_bvh(mx, d, ctx)
    rgb_all, depth_all, seg_all, d = mjx.render_with_segmentation(mx, d, ctx)
    p = self.height * self.width
    rgbs, depths, segs = [], [], []
    for c in range(self.num_cameras):
      px = jax.lax.slice_in_dim(rgb_all, self._rgb_adr[c], self._rgb_adr[c] + p, axis=-1)
      rgbs.append(jnp.stack([(px >> 16) & 0xFF, (px >> 8) & 0xFF, px & 0xFF],
                            axis=-1).astype(jnp.uint8))
      dz = jax.lax.slice_in_dim(depth_all, self._depth_adr[c], self._depth_adr[c] + p,
                                axis=-1)
      depths.append(dz / jnp.asarray(self._cos[c], jnp.float32))
      sg = jax.lax.slice_in_dim(seg_all, self._seg_adr[c], self._seg_adr[c] + p,
                                axis=seg_all.ndim - 2)[..., 0]
      segs.append(sg)
    if data.geom_xpos.ndim == 2 and rgb_all.ndim == 2:  # unbatched call, num_worlds == 1
      rgbs, depths, segs = [[x[0] for x in xs] for xs in (rgbs, depths, segs)]
    lead = rgbs[0].shape[:-2]
    shape = lead + (self.num_cameras, self.height, self.width)
    frame = Frame(rgb=jnp.stack(rgbs, axis=len(lead)).reshape(shape + (3,)),
                  depth=jnp.stack(depths, axis=len(lead)).reshape(shape).astype(jnp.float32),
                  segmentation=jnp.stack(segs, axis=len(lead)).reshape(shape).astype(jnp.int32))
    return frame, (d if warp_data else data)

  def __call__(self, mjx_model, data) -> Frame:
    """Frame only; prefer `render` with Warp Data so the returned Data is carried on."""
    return self.render(mjx_model, data)[0]
