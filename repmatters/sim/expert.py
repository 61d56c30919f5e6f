"""Privileged-state scripted experts for lift, stack and push (pick-and-place state machines).

Each expert is a pure function `act(env, state, expert_state, key) -> (action, expert_state)` on a
single env (vmap it); `init(env)` gives the initial expert state. Phases:

  APPROACH  above the object at a safe height, yaw aligned with a cube face, fingers opened
  DESCEND   pinch down to the object's centre
  CLOSE     close until the grasp sensor reports the object (else RECOVER)
  CARRY     lift (lift: hold high for the rest of the episode) or carry above the place target
  LOWER     lower onto the place target
  RELEASE   open the fingers
  RETREAT   move up; push then starts on its next cube
  RECOVER   open and rise after a failed grasp or a drop, then APPROACH again

`noise` adds Gaussian noise (std in action units) to every action.
"""

from typing import Dict, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.sim import kinematics, rewards, scene

APPROACH, DESCEND, CLOSE, CARRY, LOWER, RELEASE, RETREAT, RECOVER = range(8)
PHASE_NAMES = ("approach", "descend", "close", "carry", "lower", "release", "retreat", "recover")

POS_GAIN = 10.0            # 1/s: velocity command per metre of error
YAW_GAIN = 8.0
OPEN_TICKS = 60.0          # ~65 mm opening: enough for a 5 cm cube, clear of the walls
SAFE_HEIGHT = 0.05         # above the object's centre while moving in x/y
CARRY_HEIGHT = 0.15        # above the resting height when lifting
XY_TOL = 0.006
YAW_TOL = 0.06
RELEASE_DROP = 0.004       # release this far above the place height
HOME_X_YAW = float(np.arctan2(kinematics.HOME_ROT[1, 0], kinematics.HOME_ROT[0, 0]))


def _plan(domain: str):
  """(object index per stage, place kind per stage): kind 0 lift, 1 on yellow, 2 t1, 3 t2."""
  if domain == "lift":
    return np.array([0]), np.array([0])
  if domain == "stack":
    return np.array([0]), np.array([1])
  if domain == "push":
    return np.array([0, 1]), np.array([2, 3])
  raise ValueError("no expert for domain %r" % domain)


def init(env) -> Dict[str, jax.Array]:
  del env
  return {"phase": jnp.array(APPROACH, jnp.int32), "timer": jnp.zeros((), jnp.int32),
          "stage": jnp.zeros((), jnp.int32)}


def _wrap_quarter(a):
  """Wrap an angle to [-pi/4, pi/4) (cube faces repeat every pi/2)."""
  return (a + np.pi / 4) % (np.pi / 2) - np.pi / 4


def _yaw_error(cube_xaxis: jax.Array, tool_yaw: jax.Array) -> jax.Array:
  cube_yaw = jnp.arctan2(cube_xaxis[1], cube_xaxis[0])
  target = tool_yaw + _wrap_quarter(cube_yaw - HOME_X_YAW - tool_yaw)
  limit = np.pi / 2 - 0.05
  target = jnp.where(target > limit, target - np.pi / 2, target)
  target = jnp.where(target < -limit, target + np.pi / 2, target)
  return target - tool_yaw


def act(env, state, expert_state: Dict[str, jax.Array], key: jax.Array,
        noise: float = 0.0) -> Tuple[jax.Array, Dict[str, jax.Array]]:
  """One expert action (single env). Returns (f32[5] action in [-1, 1], new expert state)."""
  objs, kinds = _plan(env.domain)
  p = env.privileged(state)
  stage = jnp.minimum(expert_state["stage"], len(objs) - 1)
  obj = jnp.asarray(objs)[stage]
  kind = jnp.asarray(kinds)[stage]
  phase, timer = expert_state["phase"], expert_state["timer"]
  tcp = p["tcp"]
  obj_pos = p["cube_pos"][obj]
  held = p["grasped_cube"][obj] > 0
  targets = jnp.asarray(rewards.MATCH_TARGETS)
  place = jnp.select([kind == 1, kind == 2, kind == 3],
                     [p["cube_pos"][1] + jnp.array([0.0, 0.0, 2 * scene.CUBE_HALF]),
                      targets[0], targets[1]], obj_pos)
  xy_err = jnp.linalg.norm(tcp[:2] - obj_pos[:2])
  place_xy_err = jnp.linalg.norm(obj_pos[:2] - place[:2])
  yaw_err = _yaw_error(p["cube_xaxis"][obj], p["tool_yaw"])
  fingers_open = (p["ticks_target"] <= OPEN_TICKS + 1) & (p["finger_ticks"] <= OPEN_TICKS + 12)
  carry_z = jnp.where(kind == 0, scene.CUBE_REST_Z + CARRY_HEIGHT,
                      jnp.maximum(place[2] + 0.06, scene.CUBE_REST_Z + 0.09))
  release_z = place[2] + RELEASE_DROP

  # ---- targets and finger command per phase.
  safe = obj_pos.at[2].set(obj_pos[2] + SAFE_HEIGHT)
  # Carry: rise first, move in x/y once high enough.
  high = tcp[2] > carry_z - 0.02
  carry_target = jnp.where(high, jnp.array([place[0], place[1], carry_z]) + (tcp - obj_pos),
                           jnp.array([tcp[0], tcp[1], carry_z]))
  carry_target = jnp.where(kind == 0, jnp.array([tcp[0], tcp[1], carry_z]), carry_target)
  lower_target = jnp.array([place[0], place[1], release_z]) + (tcp - obj_pos)
  retreat = jnp.array([tcp[0], tcp[1], scene.CUBE_REST_Z + 0.12])
  target = jnp.select(
      [phase == APPROACH, phase == DESCEND, phase == CLOSE, phase == CARRY, phase == LOWER,
       phase == RELEASE, phase == RETREAT],
      [safe, obj_pos, tcp, carry_target, lower_target, tcp, retreat],
      jnp.array([tcp[0], tcp[1], obj_pos[2] + SAFE_HEIGHT + 0.02]))      # RECOVER
  close = (phase == CLOSE) | (phase == CARRY) | (phase == LOWER)
  ticks_goal = jnp.where(close, scene.TICKS_MAX, OPEN_TICKS)
  ticks_goal = jnp.where((phase == RELEASE) | (phase == RETREAT), 0.0, ticks_goal)
  finger = jnp.clip((ticks_goal - p["ticks_target"]) / (scene.TICKS_MAX * 0.05), -1.0, 1.0)
  finger = jnp.where(close, 1.0, finger)
  align = (phase == APPROACH) | (phase == DESCEND)
  wrist = jnp.where(align, jnp.clip(YAW_GAIN * yaw_err, -1.0, 1.0), 0.0)
  lin = jnp.clip(POS_GAIN * (target - tcp) / 0.07, -1.0, 1.0)
  action = jnp.concatenate([lin, wrist[None], finger[None]])

  # ---- transitions.
  at_obj_z = jnp.abs(tcp[2] - obj_pos[2]) < 0.006
  new_phase = phase
  new_phase = jnp.where((phase == APPROACH) & (xy_err < XY_TOL) & (jnp.abs(yaw_err) < YAW_TOL)
                        & fingers_open & (jnp.abs(tcp[2] - safe[2]) < 0.02), DESCEND, new_phase)
  new_phase = jnp.where((phase == DESCEND) & at_obj_z, CLOSE, new_phase)
  new_phase = jnp.where((phase == DESCEND) & (xy_err > 2.5 * XY_TOL), APPROACH, new_phase)
  new_phase = jnp.where((phase == CLOSE) & held & (timer >= 3), CARRY, new_phase)
  new_phase = jnp.where((phase == CLOSE) & ~held & (timer >= 30), RECOVER, new_phase)
  lost = ((phase == CARRY) | (phase == LOWER)) & ~held
  new_phase = jnp.where(lost, RECOVER, new_phase)
  new_phase = jnp.where((phase == CARRY) & held & (kind > 0) & high & (place_xy_err < XY_TOL),
                        LOWER, new_phase)
  new_phase = jnp.where((phase == LOWER) & held & (jnp.abs(obj_pos[2] - release_z) < 0.004),
                        RELEASE, new_phase)
  new_phase = jnp.where((phase == RELEASE) & (p["finger_ticks"] < OPEN_TICKS - 20), RETREAT,
                        new_phase)
  new_phase = jnp.where((phase == RECOVER) & fingers_open & (timer >= 10), APPROACH, new_phase)
  # Push: after the first cube's retreat, start on the next one.
  next_stage = (phase == RETREAT) & (tcp[2] > scene.CUBE_REST_Z + 0.10) & (
      expert_state["stage"] < len(objs) - 1)
  new_stage = expert_state["stage"] + next_stage.astype(jnp.int32)
  new_phase = jnp.where(next_stage, APPROACH, new_phase)
  new_timer = jnp.where(new_phase == phase, timer + 1, 0)

  if noise > 0:
    action = action + noise * jax.random.normal(key, (5,))
  action = jnp.clip(action, -1.0, 1.0)
  return action, {"phase": new_phase.astype(jnp.int32), "timer": new_timer.astype(jnp.int32),
                  "stage": new_stage.astype(jnp.int32)}


def rollout(env, key: jax.Array, num_envs: int, num_steps: int, noise: float = 0.0):
  """Batched expert rollout from fresh resets (no auto-reset). Returns (final states, stacked
  per-step outputs dict: rewards [T, N, K], success [T, N], phase [T, N], action [T, N, 5])."""
  k_reset, k_act = jax.random.split(key)
  state = jax.vmap(env.reset)(jax.random.split(k_reset, num_envs))
  ex = jax.vmap(lambda _: init(env))(jnp.arange(num_envs))

  def body(carry, k):
    s, e = carry
    a, e = jax.vmap(lambda s_, e_, k_: act(env, s_, e_, k_, noise))(
        s, e, jax.random.split(k, num_envs))
    s = jax.vmap(env.step)(s, a)
    return (s, e), {"rewards": s.rewards, "success": s.info["success"], "phase": e["phase"],
                    "action": a}

  (state, _), out = jax.lax.scan(body, (state, ex), jax.random.split(k_act, num_steps))
  return state, out


# The creep of a held cube: how fast it slides down between the pads while carried (MuJoCo's soft
# friction; BUILD_NOTES.md "Grasp slip").
def held_cube_z(privileged: Dict[str, jax.Array]) -> jax.Array:
  """The grasped cube's height above the pinch point (m; 0 - tcp z when none is held), from
  `env.privileged` (single env or batched)."""
  p = privileged
  return jnp.sum(p["grasped_cube"] * p["cube_pos"][..., 2], -1) - p["tcp"][..., 2]


CREEP_SETTLE_STEPS = 20   # carried steps skipped after the grasp, while the pads settle
CREEP_MIN_STEPS = 60      # shorter carries give no creep figure


def creep_mm_per_s(phase: np.ndarray, grasp: np.ndarray, held_z: np.ndarray,
                   control_dt: float) -> np.ndarray:
  """f32[N]: per env, the rate (mm/s, negative: down) of the held cube's height relative to the
  pinch point over the env's longest stretch of CARRY steps with a grasp (the first
  CREEP_SETTLE_STEPS skipped); NaN for an env without a stretch of CREEP_MIN_STEPS.
  phase, grasp, held_z: [T, N]."""
  steps, n = phase.shape
  out = np.full(n, np.nan, np.float32)
  for e in range(n):
    carried = (phase[:, e] == CARRY) & (grasp[:, e] > 0.5)
    best, start = (0, 0), None
    for t in range(steps + 1):
      if t < steps and carried[t]:
        start = t if start is None else start
      elif start is not None:
        best = max(best, (t - start, start), key=lambda x: x[0])
        start = None
    length, first = best
    if length >= CREEP_MIN_STEPS:
      a, b = first + CREEP_SETTLE_STEPS, first + length - 1
      out[e] = (held_z[b, e] - held_z[a, e]) / ((b - a) * control_dt) * 1000.0
  return out
