"""Cartesian velocity controller: 5-D agent action -> joint position-servo targets (pure JAX).

Action a in [-1, 1]^5: TCP velocity x, y, z (x 0.07 m/s, speed norm clipped to 0.07), wrist
rotation rate (x 1 rad/s), finger speed (x 255 ticks/s). Virtual walls keep the TCP in a box above
the basket; the tool is kept pointing down (orientation P-gain 0.8) and its yaw within +-pi/2.
Joint velocities come from damped least squares on the pinch Jacobian (damping 1e-2) plus
a null-space pull toward the reference posture; they are clipped to the joint velocity limits and
integrated into the position-servo targets (FACTS §3).
"""

from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.sim import kinematics, scene

MAX_LINEAR_SPEED = 0.07
MAX_WRIST_RATE = 1.0
MAX_FINGER_SPEED = 255.0
WORKSPACE_CENTER = np.array([0.6, 0.0, 0.1698], np.float32)
# Box the TCP is kept in: the basket's inside in x/y (less a margin), z from just above the
# basket floor (pinch at a resting cube's centre is reachable) to 0.27 m.
WORKSPACE_LO = np.array([0.6 - 0.085, -0.085, scene.CUBE_REST_Z - 0.005], np.float32)
WORKSPACE_HI = np.array([0.6 + 0.085, 0.085, 0.2698], np.float32)
MAX_YAW = np.pi / 2
ORIENTATION_GAIN = 0.8 / 0.05     # 0.8 of the error per 20 Hz step
WALL_GAIN = 2.0                   # 1/s, pull back into the box when outside
DLS_DAMPING = 1e-2                # lambda; lambda^2 is added to J J^T
NULLSPACE_EPS = 1e-6              # near-exact projector for the posture term
NULLSPACE_GAIN = 0.025 / 0.05     # 0.025 of the posture error per 20 Hz step
LIMIT_MARGIN = 0.01
TARGET_LEAD = 0.1                 # rad: servo target never runs further ahead of q


class Command(NamedTuple):
  qdot: jax.Array          # f32[7] joint velocity command (rad/s)
  q_target: jax.Array      # f32[7] new integrated position target
  ticks_target: jax.Array  # f32[] new finger target in ticks (0 open .. 255 closed)
  finger_speed: jax.Array  # f32[] ticks/s command


def scale_action(action: jax.Array):
  """[-1, 1]^5 -> (linear velocity f32[3] m/s, wrist rate rad/s, finger speed ticks/s)."""
  v = action[:3] * MAX_LINEAR_SPEED
  speed = jnp.linalg.norm(v)
  v = v * jnp.minimum(1.0, MAX_LINEAR_SPEED / jnp.maximum(speed, 1e-9))
  return v, action[3] * MAX_WRIST_RATE, action[4] * MAX_FINGER_SPEED


def virtual_walls(tcp: jax.Array, v: jax.Array) -> jax.Array:
  """Zero velocity components that push the TCP out of its box; pull it back when outside."""
  lo, hi = jnp.asarray(WORKSPACE_LO), jnp.asarray(WORKSPACE_HI)
  v = jnp.where((tcp >= hi) & (v > 0), 0.0, v)
  v = jnp.where((tcp <= lo) & (v < 0), 0.0, v)
  return v + WALL_GAIN * (jnp.clip(tcp, lo, hi) - tcp)


def pinch_jacobian(xanchor: jax.Array, xaxis: jax.Array, tcp: jax.Array) -> jax.Array:
  """[6, 7] Jacobian of the pinch point (linear; angular) for the 7 arm hinges."""
  jacp = jnp.cross(xaxis, tcp[None, :] - xanchor)    # [7, 3]
  return jnp.concatenate([jacp.T, xaxis.T], axis=0)


def control(action: jax.Array, q: jax.Array, q_target: jax.Array, ticks_target: jax.Array,
            tcp: jax.Array, tool_rot: jax.Array, xanchor: jax.Array, xaxis: jax.Array,
            control_dt: float) -> Command:
  """One 20 Hz control step. q: f32[7] joint positions; tool_rot f32[3, 3]; xanchor/xaxis [7, 3]."""
  v, wz, finger_speed = scale_action(action)
  v = virtual_walls(tcp, v)
  yaw = kinematics.tool_yaw(tool_rot)
  wz = jnp.where((yaw >= MAX_YAW) & (wz > 0), 0.0, wz)
  wz = jnp.where((yaw <= -MAX_YAW) & (wz < 0), 0.0, wz)
  # Keep the tool z axis pointing down: rotate it toward -z_world.
  z_tool = tool_rot[:, 2]
  w = ORIENTATION_GAIN * jnp.cross(z_tool, jnp.array([0.0, 0.0, -1.0]))
  w = w.at[2].set(wz)
  twist = jnp.concatenate([v, w])                                     # [6]
  jac = pinch_jacobian(xanchor, xaxis, tcp)                           # [6, 7]
  jjt = jac @ jac.T
  qdot = jac.T @ jnp.linalg.solve(jjt + DLS_DAMPING ** 2 * jnp.eye(6), twist)      # [7]
  null = jnp.eye(7) - jac.T @ jnp.linalg.solve(jjt + NULLSPACE_EPS * jnp.eye(6), jac)
  qdot = qdot + null @ (NULLSPACE_GAIN * (jnp.asarray(scene.NULLSPACE_QPOS) - q))
  # Joint limits (margin) and velocity limits (uniform scaling keeps the direction).
  lo = jnp.asarray(scene.SceneRanges.lo) + LIMIT_MARGIN
  hi = jnp.asarray(scene.SceneRanges.hi) - LIMIT_MARGIN
  qdot = jnp.where((q >= hi) & (qdot > 0), 0.0, qdot)
  qdot = jnp.where((q <= lo) & (qdot < 0), 0.0, qdot)
  vlim = jnp.asarray(scene.VELOCITY_LIMITS)
  qdot = qdot / jnp.maximum(1.0, jnp.max(jnp.abs(qdot) / vlim))
  new_target = jnp.clip(q_target + qdot * control_dt, q - TARGET_LEAD, q + TARGET_LEAD)
  new_target = jnp.clip(new_target, lo, hi)
  new_ticks = jnp.clip(ticks_target + finger_speed * control_dt, 0.0, scene.TICKS_MAX)
  return Command(qdot=qdot, q_target=new_target, ticks_target=new_ticks, finger_speed=finger_speed)


def servo_ctrl(q_from: jax.Array, q_to: jax.Array, qdot: jax.Array, ticks: jax.Array,
               frac: jax.Array) -> jax.Array:
  """ctrl f32[9] for one substep: interpolated arm target plus velocity feed-forward (kv/kp*qdot
  makes the servo a PD on (target, qdot)), and both finger targets from ticks."""
  arm = q_from + frac * (q_to - q_from) + (scene.ARM_KV / scene.ARM_KP) * qdot
  finger = ticks / scene.TICKS_MAX * scene.FINGER_STROKE
  return jnp.concatenate([arm, jnp.stack([finger, finger])])
