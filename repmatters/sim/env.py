"""The Sawyer lift / stack / push basket env (MuJoCo Playground style, pure and vmappable)."""

import functools
from typing import Any, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import ml_collections
import mujoco
import numpy as np
from mujoco import mjx

from repmatters import overrides
from repmatters.sim import controller, kinematics, layout, rewards, scene
from repmatters.sim.types import State

PROPRIO_SIZE = 45      # per frame: q 7, qvel 7, torque 7, finger ticks 1 / ticks/s 1, F/T 6,
                       # grasp 1, TCP pose 7, last command 8
PROPRIO_HISTORY = 3    # current frame and the two previous ones (paper: history 2)
CUBE_FEATURES = 13     # pos 3, quat 4, linear vel 3, angular vel 3
FEATURES_SIZE = PROPRIO_SIZE + 3 * CUBE_FEATURES + 3 * 3   # + TCP-to-cube vectors
PUSH_LAYOUTS = ("unsolved", "balanced", "shared")         # config.push_layout's choices


def default_config() -> ml_collections.ConfigDict:
  """Env settings (see BUILD_NOTES.md for the measurements behind the physics choices)."""
  c = ml_collections.ConfigDict()
  c.control_dt = 0.05          # 20 Hz
  c.timestep = 0.005           # physics step
  c.solver_iterations = 20     # Newton iterations (at most): 5 let grasps chatter at impratio 10
  c.ls_iterations = 8
  c.impratio = scene.IMPRATIO  # friction / normal impedance ratio: a held cube slips less
  c.episode_length = 600
  c.settle_steps = 20          # physics steps that let dropped cubes come to rest at reset
  c.drop_height = 0.003        # cubes start this far above the floor
  c.cube_spread = 0.058        # cube centres within +-spread of the basket centre (x, y)
  c.cube_min_distance = 0.075  # > cube diagonal: no overlap whatever the yaw
  # Push's initial layout: "unsolved" (the lift / stack rules, and green / yellow at least
  # push_own_clearance from their own targets: `sim/layout.py`), "balanced" (the same rules,
  # green and yellow placed in a random order: "unsolved" starts yellow nearer its target) or
  # "shared" (the lift / stack one, push's until 2026-12-19: 70% of push episodes then start
  # with a cube on its own target).
  c.push_layout = "unsolved"
  c.push_own_clearance = 0.035
  c.init_tcp_lo = [0.53, -0.07, 0.17]
  c.init_tcp_hi = [0.67, 0.07, 0.26]
  c.init_yaw = float(np.pi / 4)
  c.grasp_touch_threshold = 0.5  # N on each pad
  c.impl = "auto"              # "jax" | "warp" | "auto"
  c.naconmax = 400_000         # warp: contacts over all worlds
  c.njmax = 300                # warp: constraints per world
  return c


def _full_precision(fn):
  """Traces `fn` with float32 matmuls. XLA runs float32 matmuls as TF32 (10-bit mantissa) on
  NVIDIA GPUs by default; MJX's constraint solver and the controller's least squares are
  matmuls, and on the H200 (JAX physics) a held cube crept out of the gripper as fast at
  impratio 10 as at 1, unlike on the CPU (BUILD_NOTES.md "Grasp slip"). No effect on CPU."""
  @functools.wraps(fn)
  def wrapped(*args, **kwargs):
    with jax.default_matmul_precision("highest"):
      return fn(*args, **kwargs)
  return wrapped


def resolve_impl(impl: str) -> str:
  """'auto' -> 'warp' when warp-lang imports and a GPU is present, else 'jax'."""
  if impl not in ("auto", "jax", "warp"):
    raise ValueError("impl must be 'auto', 'jax' or 'warp', got %r" % (impl,))
  if impl != "auto":
    return impl
  try:
    import warp  # noqa: F401
  except Exception:  # pylint: disable=broad-except
    return "jax"
  return "warp" if jax.default_backend() == "gpu" else "jax"


def _mat_to_quat(r: jax.Array) -> jax.Array:
  """Rotation matrix -> unit quaternion (w, x, y, z) with w >= 0 (branch-free, robust)."""
  w = jnp.sqrt(jnp.maximum(0.0, 1 + r[0, 0] + r[1, 1] + r[2, 2])) / 2
  x = jnp.sqrt(jnp.maximum(0.0, 1 + r[0, 0] - r[1, 1] - r[2, 2])) / 2
  y = jnp.sqrt(jnp.maximum(0.0, 1 - r[0, 0] + r[1, 1] - r[2, 2])) / 2
  z = jnp.sqrt(jnp.maximum(0.0, 1 - r[0, 0] - r[1, 1] + r[2, 2])) / 2
  x = jnp.copysign(x, r[2, 1] - r[1, 2])
  y = jnp.copysign(y, r[0, 2] - r[2, 0])
  z = jnp.copysign(z, r[1, 0] - r[0, 1])
  q = jnp.array([w, x, y, z])
  return q / jnp.linalg.norm(q)


class SawyerBasketEnv:
  """One env of the basket cell; `reset` and `step` are pure (jit / vmap them)."""

  def __init__(self, domain: str, config: Optional[ml_collections.ConfigDict] = None,
               cameras: Sequence[str] = (), image_size: int = 64, render_backend: str = "auto",
               observe_qpos: bool = False):
    """observe_qpos: obs['qpos'] f32[nq] in place of obs['images']: the env renders no images,
    and a pixel agent renders its cameras from the stored qpos with `self.renderer` (the JAX
    backend) when it reads them (repmatters.agents.inputs.make_pixel_decoder)."""
    if domain not in rewards.DOMAINS:
      raise ValueError("unknown task domain %r: choose one of %s"
                       % (domain, ", ".join(sorted(rewards.DOMAINS))))
    self.domain = domain
    self.config = config = config or default_config()
    self.task_names, self.main_task = rewards.DOMAINS[domain]
    self.main_task_index = self.task_names.index(self.main_task)
    self.main_task_max = rewards.REWARD_MAX[self.main_task]
    self.action_size = 5
    self.impl = resolve_impl(config.impl)
    self.mj_model = scene.build_mj_model(config.timestep, config.solver_iterations,
                                         config.ls_iterations, config.impratio)
    if config.push_layout not in PUSH_LAYOUTS:
      raise ValueError("push_layout must be one of %s, got %r" % (PUSH_LAYOUTS, config.push_layout))
    self.n_substeps = int(round(config.control_dt / config.timestep))
    if abs(self.n_substeps * config.timestep - config.control_dt) > 1e-9:
      raise ValueError("control_dt must be a multiple of timestep")
    self.mjx_model = mjx.put_model(self.mj_model, impl=self.impl)
    self.ids = scene.SceneIds(self.mj_model)
    self.match_targets = rewards.MATCH_TARGETS
    self.cameras = tuple(cameras)
    self.image_size = image_size
    self.observe_qpos = bool(observe_qpos)
    self.renderer = None
    if self.cameras:
      unknown = [c for c in self.cameras if c not in scene.CAMERA_NAMES]
      if unknown:
        raise ValueError("unknown cameras %s: choose from %s" % (unknown, scene.CAMERA_NAMES))
      from repmatters import render  # pylint: disable=import-outside-toplevel
      if self.observe_qpos and render_backend not in ("auto", "jax"):
        raise ValueError("observe_qpos renders images from a stored qpos with the jax renderer, "
                         "not %r: pass render_backend='jax'" % render_backend)
      self.renderer = render.make_renderer(
          self.mj_model, cameras=self.cameras, height=image_size, width=image_size,
          backend="jax" if self.observe_qpos else render_backend)

  # ------------------------------------------------------------------ helpers
  def _make_data(self):
    if self.impl == "warp":
      return mjx.make_data(self.mj_model, impl="warp", naconmax=self.config.naconmax,
                           njmax=self.config.njmax)
    return mjx.make_data(self.mjx_model, impl="jax")

  def _sample_cubes(self, key: jax.Array) -> jax.Array:
    """f32[3, 2] cube xy (`sim/layout.py`): pairwise >= cube_min_distance, none that close to
    another cube's MATCH target; push with `push_layout="unsolved"` or `"balanced"` also keeps
    green and yellow push_own_clearance from their own."""
    c = self.config
    push_layout = c.push_layout if self.domain == "push" else "shared"
    unsolved = push_layout != "shared"
    sample = (layout.sample_balanced_layout if push_layout == "balanced"
              else layout.sample_cube_layout)
    return sample(
        key, center=jnp.asarray(scene.BASKET_CENTER[:2]),
        targets=jnp.asarray(self.match_targets[:, :2]), spread=c.cube_spread,
        min_distance=c.cube_min_distance,
        own_clearance=c.push_own_clearance if unsolved else 0.0,
        attempts=32 if unsolved else 4, candidates=256 if unsolved else 128)

  def _facts(self, data) -> rewards.Facts:
    ids = self.ids
    cube_pos = data.xpos[ids.cube_body]                               # [3, 3]
    return rewards.Facts(tcp=data.site_xpos[ids.pinch_site], green=cube_pos[0],
                         yellow=cube_pos[1], grasp=self._grasp_flag(data))

  def _finger_closure(self, data) -> jax.Array:
    return jnp.mean(data.qpos[self.ids.finger_qpos])

  def _cubes_between_pads(self, data) -> Tuple[jax.Array, jax.Array]:
    """(bool[3] cube centre between the pads, bool[3] both pads press on it, fingers not closed).

    Pressing is measured geometrically (backend independent): the cube's half-width along the
    closing axis is at least half the pad gap less 2 mm.
    """
    ids = self.ids
    tcp = data.site_xpos[ids.pinch_site]
    rot = data.site_xmat[ids.pinch_site].reshape(3, 3)
    cube_rot = data.xmat[ids.cube_body].reshape(3, 3, 3)
    local = (data.xpos[ids.cube_body] - tcp) @ rot                     # [3, 3] in tool frame
    closing = rot[:, 1]
    half_width = scene.CUBE_HALF * jnp.sum(jnp.abs(jnp.einsum("cij,i->cj", cube_rot, closing)), -1)
    closure = self._finger_closure(data)
    between = ((jnp.abs(local[:, 0]) < scene.PAD_HALF[0] + scene.CUBE_HALF)
               & (jnp.abs(local[:, 2]) < scene.PAD_HALF[2] + scene.CUBE_HALF)
               & (jnp.abs(local[:, 1]) < 0.01))
    pressing = ((half_width >= scene.FINGER_STROKE - closure - 0.002)
                & (closure < scene.FINGER_STROKE - 0.001))
    return between, pressing

  def _grasp_flag(self, data) -> jax.Array:
    """Inward grasp: both pads press on a cube while the fingers are not fully closed."""
    between, pressing = self._cubes_between_pads(data)
    return jnp.any(between & pressing).astype(jnp.float32)

  def grasped_cube(self, data) -> jax.Array:
    """f32[3]: which cube (green, yellow, blue) is held between the pads (privileged)."""
    between, pressing = self._cubes_between_pads(data)
    return (between & jnp.any(between & pressing)).astype(jnp.float32)

  def _proprio_frame(self, data, last_cmd: jax.Array, grasp: jax.Array) -> jax.Array:
    ids = self.ids
    q = data.qpos[ids.arm_qpos]
    qd = data.qvel[ids.arm_dof]
    tau = data.actuator_force[:7]
    ticks = self._finger_closure(data) / scene.FINGER_STROKE * scene.TICKS_MAX
    ticks_vel = jnp.mean(data.qvel[ids.finger_dof]) / scene.FINGER_STROKE * scene.TICKS_MAX
    ft = jnp.concatenate([data.sensordata[ids.force_adr:ids.force_adr + 3],
                          data.sensordata[ids.torque_adr:ids.torque_adr + 3]])
    tcp = data.site_xpos[ids.pinch_site]
    tcp_quat = _mat_to_quat(data.site_xmat[ids.pinch_site].reshape(3, 3))
    return jnp.concatenate([q, qd, tau, ticks[None] / scene.TICKS_MAX,
                            ticks_vel[None] / scene.TICKS_MAX, ft, grasp[None], tcp, tcp_quat,
                            last_cmd])

  def _cube_features(self, data) -> jax.Array:
    ids = self.ids
    pos = data.qpos[ids.cube_qpos[:, None] + np.arange(3)]            # [3, 3]
    quat = data.qpos[ids.cube_qpos[:, None] + 3 + np.arange(4)]       # [3, 4]
    quat = quat * jnp.where(quat[:, :1] < 0, -1.0, 1.0)
    vel = data.qvel[ids.cube_dof[:, None] + np.arange(6)]             # [3, 6]
    tcp = data.site_xpos[ids.pinch_site]
    return jnp.concatenate([jnp.concatenate([pos, quat, vel], -1).ravel(), (pos - tcp).ravel()])

  def _observe(self, data, info) -> Tuple[Dict[str, jax.Array], jax.Array, jax.Array]:
    facts = self._facts(data)
    frame = self._proprio_frame(data, info["last_cmd"], facts.grasp)
    hist = info["proprio_history"]                                     # [H-1, P]
    proprio = jnp.concatenate([frame[None], hist], 0)                  # [H, P]
    obs = {"proprio": proprio.ravel(),
           "features": jnp.concatenate([frame, self._cube_features(data)])}
    if self.observe_qpos:
      obs["qpos"] = data.qpos.astype(jnp.float32)
    return obs, proprio[:-1], facts

  def _rewards(self, facts: rewards.Facts) -> Tuple[jax.Array, Dict[str, jax.Array]]:
    values = {name: rewards.REWARDS[name](facts).astype(jnp.float32) for name in self.task_names}
    return jnp.stack([values[n] for n in self.task_names]), values

  def _render(self, data):
    if self.renderer is None or self.observe_qpos:  # (a qpos observer's agent renders them)
      return None
    return self.renderer(self.mjx_model, data).rgb

  # ------------------------------------------------------------------ API
  @_full_precision
  def reset(self, key: jax.Array) -> State:
    """Cubes dropped at random in the basket and settled, TCP at a random pose in the workspace.

    Push with `push_layout="unsolved"` keeps green and yellow off their MATCH targets.
    """
    c = self.config
    ids = self.ids
    k_cube, k_yaw, k_tcp, k_tyaw, k_next = jax.random.split(key, 5)
    xy = self._sample_cubes(k_cube)                                    # [3, 2]
    cube_yaw = jax.random.uniform(k_yaw, (3,), minval=-np.pi, maxval=np.pi)
    tcp = jax.random.uniform(k_tcp, (3,), minval=jnp.asarray(c.init_tcp_lo),
                             maxval=jnp.asarray(c.init_tcp_hi))
    tool_yaw = jax.random.uniform(k_tyaw, (), minval=-c.init_yaw, maxval=c.init_yaw)
    q_arm = kinematics.solve_ik(tcp, tool_yaw)
    data = self._make_data()
    qpos = jnp.asarray(self.mj_model.qpos0)
    qpos = qpos.at[ids.arm_qpos].set(q_arm)
    for i in range(3):
      a = ids.cube_qpos[i]
      qpos = qpos.at[a:a + 3].set(jnp.array([xy[i, 0], xy[i, 1], scene.CUBE_REST_Z + c.drop_height]))
      qpos = qpos.at[a + 3:a + 7].set(jnp.array([jnp.cos(cube_yaw[i] / 2), 0.0, 0.0,
                                                 jnp.sin(cube_yaw[i] / 2)]))
    ctrl = controller.servo_ctrl(q_arm, q_arm, jnp.zeros(7), jnp.zeros(()), 1.0)
    data = data.replace(qpos=qpos, qvel=jnp.zeros_like(data.qvel), ctrl=ctrl)
    data = jax.lax.fori_loop(0, c.settle_steps, lambda _, d: mjx.step(self.mjx_model, d), data)
    info = {
        "step": jnp.zeros((), jnp.int32),
        "rng": k_next,
        "q_target": q_arm,
        "ticks_target": jnp.zeros(()),
        "last_cmd": jnp.zeros(8),
        "proprio_history": jnp.zeros((PROPRIO_HISTORY - 1, PROPRIO_SIZE)),
        "success": jnp.zeros(()),
        "initial_rewards": jnp.zeros(len(self.task_names)),
    }
    obs, hist, facts = self._observe(data, info)
    info["proprio_history"] = jnp.broadcast_to(obs["proprio"][:PROPRIO_SIZE],
                                               (PROPRIO_HISTORY - 1, PROPRIO_SIZE))
    obs["proprio"] = jnp.tile(obs["proprio"][:PROPRIO_SIZE], PROPRIO_HISTORY)
    rew, values = self._rewards(facts)
    info["initial_rewards"] = rew
    images = self._render(data)
    if images is not None:
      obs["images"] = images
    metrics = {"reward/" + k: v for k, v in values.items()}
    metrics.update(bad_actions=jnp.zeros(()), nan_physics=jnp.zeros(()))
    return State(data=data, obs=obs, reward=rew[self.main_task_index], rewards=rew,
                 done=jnp.zeros(()), metrics=metrics, info=info)

  @_full_precision
  def step(self, state: State, action: jax.Array) -> State:
    """One 20 Hz control step: controller, `n_substeps` physics steps, observation, rewards."""
    ids = self.ids
    data = state.data
    info = dict(state.info)
    action = jnp.asarray(action, jnp.float32)
    finite = jnp.isfinite(action)
    bad = jnp.sum(~finite).astype(jnp.float32)
    action = jnp.clip(jnp.where(finite, action, 0.0), -1.0, 1.0)
    q = data.qpos[ids.arm_qpos]
    cmd = controller.control(
        action, q, info["q_target"], info["ticks_target"], data.site_xpos[ids.pinch_site],
        data.site_xmat[ids.pinch_site].reshape(3, 3), data.xanchor[ids.arm_joint],
        data.xaxis[ids.arm_joint], self.config.control_dt)

    def substep(i, d):
      frac = (i + 1.0) / self.n_substeps
      ctrl = controller.servo_ctrl(info["q_target"], cmd.q_target, cmd.qdot, cmd.ticks_target,
                                   frac)
      return mjx.step(self.mjx_model, d.replace(ctrl=ctrl))

    data = jax.lax.fori_loop(0, self.n_substeps, substep, data)
    nan = ~(jnp.all(jnp.isfinite(data.qpos)) & jnp.all(jnp.isfinite(data.qvel)))
    info["q_target"] = cmd.q_target
    info["ticks_target"] = cmd.ticks_target
    info["last_cmd"] = jnp.concatenate([cmd.qdot, cmd.finger_speed[None] / scene.TICKS_MAX])
    obs, hist, facts = self._observe(data, info)
    info["proprio_history"] = hist
    rew, values = self._rewards(facts)
    # NaN physics: zero what the learner would read and end the episode.
    rew = jnp.where(nan, 0.0, rew)
    obs = jax.tree.map(lambda x: jnp.where(nan, 0.0, x), obs)
    images = self._render(data)
    if images is not None:
      obs["images"] = jnp.where(nan, jnp.zeros_like(images), images)
    info["step"] = state.info["step"] + 1
    info["success"] = (rew[self.main_task_index] >= self.main_task_max).astype(jnp.float32)
    done = ((info["step"] >= self.config.episode_length) | nan).astype(jnp.float32)
    metrics = {"reward/" + k: jnp.where(nan, 0.0, v) for k, v in values.items()}
    metrics.update(bad_actions=bad, nan_physics=nan.astype(jnp.float32))
    return State(data=data, obs=obs, reward=rew[self.main_task_index], rewards=rew, done=done,
                 metrics=metrics, info=info)

  # ------------------------------------------------------------------ privileged access
  def privileged(self, state: State) -> Dict[str, jax.Array]:
    """Ground truth the experts and the dataset read (single env)."""
    data = state.data
    ids = self.ids
    rot = data.site_xmat[ids.pinch_site].reshape(3, 3)
    cube_rot = data.xmat[ids.cube_body].reshape(3, 3, 3)
    return {
        "tcp": data.site_xpos[ids.pinch_site],
        "tool_yaw": kinematics.tool_yaw(rot),
        "cube_pos": data.xpos[ids.cube_body],
        "cube_quat": data.xquat[ids.cube_body],
        "cube_xaxis": cube_rot[:, :, 0],
        "finger_ticks": self._finger_closure(data) / scene.FINGER_STROKE * scene.TICKS_MAX,
        "ticks_target": state.info["ticks_target"],
        "grasp": self._grasp_flag(data),
        "grasped_cube": self.grasped_cube(data),
    }


def parse_overrides(assignments: Sequence[str]) -> Dict[str, Any]:
  """['name=value', ...] -> {name: value}, typed as `default_config()`'s field (for flags)."""
  defaults = default_config()
  out = {}
  for assignment in assignments:
    name, text = overrides.split_assignment(assignment, "env override")
    if name not in defaults:
      raise ValueError("unknown env config key %r: choose from %s"
                       % (name, ", ".join(sorted(defaults.keys()))))
    try:
      out[name] = overrides.typed_like(defaults[name], text.strip(), "env config key %r" % name)
    except TypeError as e:
      raise ValueError(str(e)) from e
  return out


def make_env(domain: str, config: Optional[ml_collections.ConfigDict] = None,
             cameras: Sequence[str] = (), image_size: int = 64, impl: Optional[str] = None,
             render_backend: str = "auto", observe_qpos: bool = False,
             **overrides) -> SawyerBasketEnv:
  """`make_env("lift" | "stack" | "push", cameras=(...), image_size=64, impl="auto")`."""
  config = config or default_config()
  config = ml_collections.ConfigDict(config.to_dict())
  if impl is not None:
    config.impl = impl
  for k, v in overrides.items():
    if k not in config:
      raise ValueError("unknown env config key %r" % k)
    config[k] = v
  return SawyerBasketEnv(domain, config, cameras=cameras, image_size=image_size,
                         render_backend=render_backend, observe_qpos=observe_qpos)
