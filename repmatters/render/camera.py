"""Pinhole cameras in MuJoCo's convention, and the lights' world poses.

A MuJoCo camera looks down its local -z axis with +y up and +x right; `cam_fovy`
is the vertical field of view in degrees. Pixel (row r, col c) of an H x W
image, row 0 at the top, is the ray through the pixel centre:

  x = (2 (c + 0.5) / W - 1) tan(fovy / 2) W / H
  y = (1 - 2 (r + 0.5) / H) tan(fovy / 2)
  dir_cam = normalize(x, y, -1),   dir_world = cam_xmat @ dir_cam

which is the same ray as mujoco.Renderer and MuJoCo Warp's renderer cast.
"""

from typing import Sequence, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

# f32 matmuls on GPU default to TF32 (~1e-3 relative error): use full precision
HIGHEST = jax.lax.Precision.HIGHEST


def pixel_directions(fovy_deg, height: int, width: int, xnp=jnp, dtype=np.float32):
  """Unit ray directions in the camera frame, one per pixel, row-major.

  Args:
    fovy_deg: f[...] vertical field of view in degrees.
    height: image height H.
    width: image width W.
    xnp: array module (jnp or np).
    dtype: float dtype of the result.

  Returns:
    f[..., H*W, 3] unit directions (camera looks down -z).
  """
  fovy_deg = xnp.asarray(fovy_deg, dtype=dtype)
  tan = xnp.tan(0.5 * xnp.deg2rad(fovy_deg))[..., None]  # [..., 1]
  cols = (2.0 * (xnp.arange(width, dtype=dtype) + 0.5) / width - 1.0)
  rows = (1.0 - 2.0 * (xnp.arange(height, dtype=dtype) + 0.5) / height)
  x = xnp.tile(cols, height) * (tan * (width / height))  # [..., P]
  y = xnp.repeat(rows, width) * tan  # [..., P]
  z = -xnp.ones_like(x)
  d = xnp.stack([x, y, z], axis=-1)
  return d / xnp.linalg.norm(d, axis=-1, keepdims=True)


def camera_ids(mj_model: mujoco.MjModel, cameras: Sequence[str | int]) -> np.ndarray:
  """Camera names or indices -> int[C] camera ids; checks they are plain pinholes."""
  ids = []
  for cam in cameras:
    cid = cam if isinstance(cam, (int, np.integer)) else mujoco.mj_name2id(
        mj_model, mujoco.mjtObj.mjOBJ_CAMERA, cam)
    if not 0 <= cid < mj_model.ncam:
      raise ValueError(f"camera {cam!r} not in the model (ncam={mj_model.ncam})")
    if mj_model.cam_projection[cid] != mujoco.mjtProjection.mjPROJ_PERSPECTIVE:
      raise ValueError(f"camera {cam!r}: only perspective cameras are supported")
    if mj_model.cam_sensorsize[cid, 1] != 0:
      raise ValueError(f"camera {cam!r}: sensorsize/focal intrinsics are not supported; use fovy")
    ids.append(int(cid))
  return np.asarray(ids, dtype=np.int32)


def world_rays(mj_model: mujoco.MjModel, mj_data: mujoco.MjData, cam_id: int,
               height: int, width: int) -> Tuple[np.ndarray, np.ndarray]:
  """float64 pixel rays in the world frame (for tests against mujoco.mj_ray).

  Returns:
    origin f64[3] (the camera position) and unit directions f64[H*W, 3].
  """
  d = pixel_directions(mj_model.cam_fovy[cam_id], height, width, xnp=np, dtype=np.float64)
  xmat = mj_data.cam_xmat[cam_id].reshape(3, 3)
  return mj_data.cam_xpos[cam_id].copy(), d @ xmat.T


def light_poses(mj_model: mujoco.MjModel, mjx_model, data) -> Tuple[jax.Array, jax.Array]:
  """World positions and directions of the model's lights.

  MJX's JAX implementation does not compute light poses, so they are rebuilt
  from the light's body (fixed, track and trackcom modes).

  Returns:
    pos f[L, 3], dir f[L, 3] (unit).
  """
  nl = mj_model.nlight
  if nl == 0:
    return jnp.zeros((0, 3)), jnp.zeros((0, 3))
  body = mj_model.light_bodyid
  mode = mj_model.light_mode
  xpos = data.xpos[body]  # [L, 3]
  xmat = data.xmat[body]  # [L, 3, 3]
  pos_fixed = xpos + jnp.einsum("lij,lj->li", xmat, mjx_model.light_pos, precision=HIGHEST)
  dir_fixed = jnp.einsum("lij,lj->li", xmat, mjx_model.light_dir, precision=HIGHEST)
  pos0 = jnp.asarray(mj_model.light_pos0, dtype=jnp.float32)
  dir0 = jnp.asarray(mj_model.light_dir0, dtype=jnp.float32)
  poscom0 = jnp.asarray(mj_model.light_poscom0, dtype=jnp.float32)
  track = jnp.asarray(mode == int(mujoco.mjtCamLight.mjCAMLIGHT_TRACK))[:, None]
  trackcom = jnp.asarray(mode == int(mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM))[:, None]
  if np.any(mode >= int(mujoco.mjtCamLight.mjCAMLIGHT_TARGETBODY)):
    raise ValueError("target-body light modes are not supported by the renderer")
  pos = jnp.where(track, xpos + pos0, jnp.where(trackcom, data.subtree_com[body] + poscom0,
                                                pos_fixed))
  direc = jnp.where(track | trackcom, dir0, dir_fixed)
  direc = direc / jnp.maximum(jnp.linalg.norm(direc, axis=-1, keepdims=True), 1e-12)
  return pos, direc
