"""From a stored qpos to everything a frame shows: kinematics, factors, rewards, images.

Everything the dataset stores besides the raw state (factors, the 8 task rewards) and every image a
reader renders is a pure function of `qpos` through `SceneView`: kinematics of the JAX MJX model
(no collision, no dynamics), so stored factors, rewards and re-rendered frames always agree.

Note: an env state after `mjx.step` holds body poses of the *previous* physics substep (MuJoCo
integrates after `forward`); `SceneView.kinematics(qpos)` recomputes them for the stored qpos.
"""

from typing import Dict, Sequence, Tuple

import jax
import jax.numpy as jnp
import mujoco
import numpy as np

from repmatters import render
from repmatters import sim
from repmatters.sim.env import _mat_to_quat  # pylint: disable=protected-access
from repmatters.sim import rewards as rewards_lib
from repmatters.sim import scene

CUBES = scene.CUBE_NAMES                                   # ('green', 'yellow', 'blue')
REWARD_NAMES = tuple(rewards_lib.REWARDS)                  # all 8 tasks, fixed order
FACTOR_NAMES = (tuple(f"{c}_{a}" for c in CUBES for a in "xyz")
                + tuple(f"{c}_q{a}" for c in CUBES for a in "wxyz")
                + ("tcp_x", "tcp_y", "tcp_z", "tcp_qw", "tcp_qx", "tcp_qy", "tcp_qz",
                   "gripper_opening"))
# Segmentation labels: 0 background (table, basket), 1..3 the cubes, 4 the robot (arm, gripper).
SEGMENT_NAMES = ("background",) + CUBES + ("robot",)
LIFT_HEIGHT = 0.03                                         # "lifted": z > rest + 3 cm


def factor_vector(f: Dict[str, jax.Array]) -> jax.Array:
  """Named factors (leading axes ...) -> f32[..., 29] in FACTOR_NAMES order."""
  lead = f["tcp_pos"].shape[:-1]
  return jnp.concatenate([
      jnp.reshape(f["cube_pos"], lead + (9,)), jnp.reshape(f["cube_quat"], lead + (12,)),
      f["tcp_pos"], f["tcp_quat"], f["gripper"][..., None]], axis=-1).astype(jnp.float32)


def factor_vector_np(f: Dict[str, np.ndarray]) -> np.ndarray:
  """numpy twin of `factor_vector` (host side, no device round trip)."""
  lead = f["tcp_pos"].shape[:-1]
  return np.concatenate([
      np.reshape(f["cube_pos"], lead + (9,)), np.reshape(f["cube_quat"], lead + (12,)),
      f["tcp_pos"], f["tcp_quat"], np.asarray(f["gripper"])[..., None]], axis=-1).astype(
          np.float32)


def _quat_to_mat_np(q: np.ndarray) -> np.ndarray:
  """Unit quaternions f[..., 4] (w x y z) -> rotation matrices f[..., 3, 3]."""
  q = np.asarray(q, np.float64)
  q = q / np.maximum(np.linalg.norm(q, axis=-1, keepdims=True), 1e-12)
  w, x, y, z = np.moveaxis(q, -1, 0)
  return np.stack([
      np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], -1),
      np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], -1),
      np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], -1)], -2)


def _symmetric_yaw(rot: np.ndarray, period: float, cube: bool) -> np.ndarray:
  """Yaw f[...] in [0, period) of rotations f[..., 3, 3] under the object's symmetry.

  cube: the body axis nearest world z is "up" (any face may be); the yaw is that of the next
  body axis projected on the xy plane. Otherwise (the tool, z axis down): the body x axis's yaw.
  """
  if cube:
    up = np.argmax(np.abs(rot[..., 2, :]), axis=-1)                    # [...] body axis index
    side = np.take_along_axis(rot, ((up + 1) % 3)[..., None, None].repeat(3, -2), -1)[..., 0]
  else:
    side = rot[..., :, 0]
  return np.mod(np.arctan2(side[..., 1], side[..., 0]), period)


def identifiable_factors(factors: np.ndarray, names: Sequence[str]
                         ) -> Tuple[np.ndarray, Tuple[str, ...]]:
  """The factors an image determines, for disentanglement metrics. f[N, K] -> f[N, K'], names.

  Quaternion components are not functions of the image: q and -q are one rotation, a cube looks
  the same after any quarter turn, the two-finger gripper after a half turn. For FACTOR_NAMES
  factors each cube's quaternion becomes its yaw modulo 90 degrees and the TCP's its yaw modulo
  180 (radians); positions and the gripper opening stay: 17 factors. Other factor sets (e.g. the
  synthetic source's) are returned unchanged.
  """
  names = tuple(names)
  factors = np.asarray(factors)
  if names != FACTOR_NAMES:
    return factors, names
  col = {n: i for i, n in enumerate(names)}
  quat = lambda prefix: factors[:, [col[f"{prefix}_q{a}"] for a in "wxyz"]]
  keep = [f"{c}_{a}" for c in CUBES for a in "xyz"] + ["tcp_x", "tcp_y", "tcp_z",
                                                        "gripper_opening"]
  yaws = [_symmetric_yaw(_quat_to_mat_np(quat(c)), 0.5 * np.pi, True) for c in CUBES]
  yaws.append(_symmetric_yaw(_quat_to_mat_np(quat("tcp")), np.pi, False))
  out = np.concatenate([factors[:, [col[n] for n in keep]], np.stack(yaws, -1)], -1)
  out_names = tuple(keep) + tuple(f"{c}_yaw_mod90" for c in CUBES) + ("tcp_yaw_mod180",)
  return out.astype(np.float32), out_names


def segment_table(mj_model: mujoco.MjModel) -> np.ndarray:
  """int32[ngeom + 1]: label of geom id g at index g + 1 (index 0: background, id -1)."""
  ids = scene.SceneIds(mj_model)
  table = np.zeros(mj_model.ngeom + 1, np.int32)
  base = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, "base")
  for g in range(mj_model.ngeom):
    body = int(mj_model.geom_bodyid[g])
    if body in [int(b) for b in ids.cube_body]:
      table[g + 1] = 1 + [int(b) for b in ids.cube_body].index(body)
    elif body != 0 and int(mj_model.body_rootid[body]) == base:
      table[g + 1] = len(SEGMENT_NAMES) - 1
  return table


class SceneView:
  """Pure functions of a single qpos f32[nq] (vmap them): kinematics, factors, rewards, frames."""

  def __init__(self, cameras: Sequence[str] = (), height: int = 64, width: int = 64,
               shadows: bool = False):
    self.env = sim.make_env("lift", impl="jax")
    self.mj_model = self.env.mj_model
    self.model = self.env.mjx_model                         # JAX implementation
    self.ids = self.env.ids
    self.cameras = tuple(cameras)
    self.height, self.width = int(height), int(width)
    self.renderer = None
    if self.cameras:
      camera_slots(self.cameras)
      self.renderer = render.make_renderer(self.mj_model, cameras=self.cameras, height=height,
                                           width=width, shadows=shadows, backend="jax")
      self.cam_ids = np.array([self.ids.camera[c] for c in self.cameras], np.int32)
    self.labels = segment_table(self.mj_model)

  def kinematics(self, qpos: jax.Array):
    """qpos f32[nq] -> mjx.Data with body, geom, site and camera poses of that qpos."""
    return render.posed_data(self.model, qpos)

  def factors(self, d) -> Dict[str, jax.Array]:
    """Ground-truth factors of kinematics data `d` (quaternions w x y z, w >= 0)."""
    ids = self.ids
    quat = d.xquat[ids.cube_body]                                     # [3, 4]
    quat = quat * jnp.where(quat[:, :1] < 0, -1.0, 1.0)
    closure = jnp.mean(d.qpos[ids.finger_qpos])
    return {
        "cube_pos": d.xpos[ids.cube_body],                            # [3, 3]
        "cube_quat": quat,
        "tcp_pos": d.site_xpos[ids.pinch_site],                       # [3]
        "tcp_quat": _mat_to_quat(d.site_xmat[ids.pinch_site].reshape(3, 3)),
        "gripper": 2.0 * (scene.FINGER_STROKE - closure),             # [] metres, 0.085 open
    }

  def rewards(self, d) -> jax.Array:
    """f32[8]: every task's reward (REWARD_NAMES order) at kinematics data `d`."""
    facts = self.env._facts(d)  # pylint: disable=protected-access
    return jnp.stack([rewards_lib.REWARDS[n](facts).astype(jnp.float32) for n in REWARD_NAMES])

  def images(self, d) -> jax.Array:
    """u8[C, H, W, 3] of all the view's cameras."""
    return self.renderer(self.model, d).rgb

  def project(self, d, points: jax.Array, cam: jax.Array) -> jax.Array:
    """World points f32[N, 3] -> pixel (x, y) f32[N, 2] in camera slot `cam` (pixel centres at
    j + 0.5, i + 0.5)."""
    cid = jnp.asarray(self.cam_ids)[cam]
    pos, rot = d.cam_xpos[cid], d.cam_xmat[cid].reshape(3, 3)
    local = (points - pos) @ rot                                      # [N, 3] camera frame
    tan = jnp.tan(0.5 * jnp.deg2rad(jnp.asarray(self.mj_model.cam_fovy, jnp.float32)[cid]))
    depth = jnp.maximum(-local[:, 2], 1e-6)
    x_ndc = local[:, 0] / depth / (tan * self.width / self.height)
    y_ndc = local[:, 1] / depth / tan
    return jnp.stack([(x_ndc + 1.0) * 0.5 * self.width, (1.0 - y_ndc) * 0.5 * self.height], -1)

  def frame(self, qpos: jax.Array, cam: jax.Array) -> Dict[str, jax.Array]:
    """One frame of camera slot `cam` (int32[]) at qpos f32[nq].

    Returns images u8[H, W, 3], segmentation i32[H, W] (SEGMENT_NAMES labels), object_centres
    f32[3, 2] (cube centres in pixels), object_visible bool[3] (some pixel of the cube shows).
    """
    d = self.kinematics(qpos)
    fr = self.renderer(self.model, d)
    seg = jnp.asarray(self.labels)[fr.segmentation[cam] + 1]          # [H, W]
    visible = jnp.stack([jnp.any(seg == k + 1) for k in range(len(CUBES))])
    return {"images": fr.rgb[cam], "segmentation": seg,
            "object_centres": self.project(d, d.xpos[self.ids.cube_body], cam),
            "object_visible": visible}


def lifted(cube_pos: np.ndarray) -> np.ndarray:
  """bool[..., 3]: each cube above its resting height by more than LIFT_HEIGHT."""
  return np.asarray(cube_pos)[..., 2] > scene.CUBE_REST_Z + LIFT_HEIGHT


def camera_slots(cameras: Sequence[str]) -> Tuple[str, ...]:
  """Validates camera names; returns them as a tuple."""
  cams = tuple(cameras)
  bad = [c for c in cams if c not in scene.CAMERA_NAMES]
  if not cams or bad:
    raise ValueError("cameras must be a non-empty subset of %s, got %s"
                     % (scene.CAMERA_NAMES, list(cams)))
  return cams
