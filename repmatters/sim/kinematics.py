"""Pure-JAX forward kinematics and inverse kinematics of the Sawyer arm to the pinch site.

Independent of the MJX backend (used at reset to place the TCP, and in tests against MuJoCo C).
"""

from typing import Tuple

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.sim import scene


def _quat_to_mat(q) -> np.ndarray:
  w, x, y, z = np.asarray(q, np.float64) / np.linalg.norm(q)
  return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                   [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                   [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


_LINK_POS = np.array([l[1] for l in scene.SAWYER_LINKS], np.float32)               # [7, 3]
_LINK_ROT = np.stack([_quat_to_mat(l[2]) for l in scene.SAWYER_LINKS]).astype(np.float32)
_HAND_POS = np.array([0.0, 0.0, 0.0245], np.float32)
_HAND_ROT = _quat_to_mat((scene.A, 0, 0, scene.A)).astype(np.float32)
_PINCH = np.array([0.0, 0.0, scene.PINCH_OFFSET], np.float32)


def _rot_z(a: jax.Array) -> jax.Array:
  c, s = jnp.cos(a), jnp.sin(a)
  z, o = jnp.zeros_like(a), jnp.ones_like(a)
  return jnp.stack([jnp.stack([c, -s, z]), jnp.stack([s, c, z]), jnp.stack([z, z, o])])


def pinch_pose(q: jax.Array) -> Tuple[jax.Array, jax.Array]:
  """q: f32[7] -> (pinch position f32[3], pinch rotation f32[3, 3]) in the world (= base) frame."""
  pos = jnp.zeros(3)
  rot = jnp.eye(3)
  for i in range(7):
    pos = pos + rot @ _LINK_POS[i]
    rot = rot @ _LINK_ROT[i] @ _rot_z(q[i])
  pos = pos + rot @ _HAND_POS
  rot = rot @ _HAND_ROT
  return pos + rot @ _PINCH, rot


# Tool frame at the home posture (pointing down); yaw is measured against its x axis.
HOME_ROT = np.asarray(jax.jit(pinch_pose)(jnp.asarray(scene.HOME_QPOS))[1])


def tool_yaw(rot: jax.Array) -> jax.Array:
  """Rotation of the tool about world z relative to the home posture, in (-pi, pi]."""
  x = rot[:, 0]
  x0 = HOME_ROT[:, 0]
  return jnp.arctan2(x0[0] * x[1] - x0[1] * x[0], x0[0] * x[0] + x0[1] * x[1])


def yaw_rotation(yaw: jax.Array) -> jax.Array:
  """Target tool rotation: the home (down-pointing) frame turned by `yaw` about world z."""
  return _rot_z(yaw) @ HOME_ROT


def rotation_error(rot_target: jax.Array, rot: jax.Array) -> jax.Array:
  """Rotation vector (world frame) taking `rot` to `rot_target` (small-angle form)."""
  r = rot_target @ rot.T
  return 0.5 * jnp.array([r[2, 1] - r[1, 2], r[0, 2] - r[2, 0], r[1, 0] - r[0, 1]])


def solve_ik(target_pos: jax.Array, target_yaw: jax.Array, q0: jax.Array = None,
             iterations: int = 40, damping: float = 1e-3) -> jax.Array:
  """Damped least squares IK for the pinch pose (position + down-pointing tool with yaw)."""
  q0 = jnp.asarray(scene.HOME_QPOS) if q0 is None else q0
  rot_target = yaw_rotation(target_yaw)
  lo = jnp.asarray(scene.SceneRanges.lo)
  hi = jnp.asarray(scene.SceneRanges.hi)

  def residual(q):
    p, r = pinch_pose(q)
    return jnp.concatenate([target_pos - p, rotation_error(rot_target, r)])

  def body(q, _):
    e = residual(q)
    jac = -jax.jacfwd(residual)(q)                                   # [6, 7]
    dq = jac.T @ jnp.linalg.solve(jac @ jac.T + damping * jnp.eye(6), e)
    return jnp.clip(q + dq, lo, hi), None

  q, _ = jax.lax.scan(body, q0, None, length=iterations)
  return q
