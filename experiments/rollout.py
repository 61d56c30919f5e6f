"""Scripted experts in a batch of envs: success rates per domain, and a GIF of the cameras.

  python experiments/rollout.py                      # lift, stack, push; 64 envs; 600 steps
  python experiments/rollout.py --tasks=lift --num_envs=8 --episode_length=200 --gif=/tmp/lift.gif

Success at the end of the episode (main task at its maximum on the last step) and ever during it,
and the creep of a held cube: how fast it slides down between the pads while the expert carries
it (mm/s; MuJoCo's soft friction lets it creep, see BUILD_NOTES.md "Grasp slip"). `--env_override`
sets sim config fields (e.g. impratio=1). States of env 0 are kept and re-rendered afterwards
(store states, render on demand).
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

import json
import time

from absl import app, flags
import jax
import jax.numpy as jnp
import numpy as np
from tqdm import tqdm

from repmatters import flag_checks
from repmatters import output_paths
from repmatters import sim
from repmatters.sim import expert

_TASKS = flags.DEFINE_list("tasks", list(sim.TASK_DOMAINS), "domains to roll out")
_NUM_ENVS = flags.DEFINE_integer("num_envs", 64, "parallel envs (episodes per domain)")
_LENGTH = flags.DEFINE_integer("episode_length", 600, "steps per episode")
_NOISE = flags.DEFINE_float("noise", 0.0, "Gaussian action noise (std, action units)")
_IMPL = flags.DEFINE_enum("impl", "auto", ["auto", "jax", "warp"], "MJX backend")
_SEED = flags.DEFINE_integer("seed", 0, "random seed")
_CHUNK = flags.DEFINE_integer("chunk", 50, "steps per jitted chunk (progress granularity)")
_GIF = flags.DEFINE_string("gif", "runs/rollout/{task}.gif", "GIF path ('' to skip); {task}")
_GIF_CAMERAS = flags.DEFINE_list("gif_cameras", list(sim.scene.CAMERA_NAMES), "cameras in the GIF")
_GIF_SIZE = flags.DEFINE_integer("gif_size", 128, "GIF frame size per camera")
_GIF_EVERY = flags.DEFINE_integer("gif_every", 4, "render every k-th step")
_JSON = flags.DEFINE_string("json_out", None, "write the success rates as JSON here")
_ENV_OVERRIDE = flags.DEFINE_multi_string("env_override", [], "sim config overrides, name=value")


def rollout(env, key, num_envs, length, noise, chunk):
  """Runs the expert; returns (success[T, N], rewards[T, N, K], qpos of env 0 [T, nq],
  phase[T, N], grasp[T, N], held_z[T, N]: the grasped cube's height above the pinch point)."""
  k_reset, k_act = jax.random.split(key)
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(k_reset, num_envs))
  ex = jax.vmap(lambda _: expert.init(env))(jnp.arange(num_envs))

  @jax.jit
  def run_chunk(state, ex, key):
    def body(carry, k):
      s, e = carry
      a, e = jax.vmap(lambda s_, e_, k_: expert.act(env, s_, e_, k_, noise))(
          s, e, jax.random.split(k, num_envs))
      s = jax.vmap(env.step)(s, a)
      p = jax.vmap(env.privileged)(s)
      return (s, e), (s.info["success"], s.rewards, s.data.qpos[0], e["phase"], p["grasp"],
                      expert.held_cube_z(p))
    return jax.lax.scan(body, (state, ex), jax.random.split(key, chunk))

  outs = []
  keys = jax.random.split(k_act, -(-length // chunk))
  for k in tqdm(keys, desc="%s rollout" % env.domain, unit="chunk"):
    (state, ex), out = run_chunk(state, ex, k)
    outs.append(jax.device_get(out))
  return tuple(np.concatenate(x)[:length] for x in zip(*outs))


def write_gif(env, qpos, path, cameras, size, every):
  from repmatters import render  # pylint: disable=import-outside-toplevel
  from repmatters.agents import runner  # pylint: disable=import-outside-toplevel
  from mujoco import mjx  # pylint: disable=import-outside-toplevel
  renderer = render.make_renderer(env.mj_model, cameras=tuple(cameras), height=size, width=size)
  data0 = env._make_data()  # pylint: disable=protected-access

  @jax.jit
  def frames(q):
    d = jax.vmap(lambda qi: mjx.forward(env.mjx_model, data0.replace(qpos=qi)))(q)
    return jax.vmap(lambda di: renderer(env.mjx_model, di).rgb)(d)      # [T, C, H, W, 3]
  fps = int(round(1.0 / (env.config.control_dt * every)))
  runner.write_gif(np.asarray(frames(jnp.asarray(qpos[::every]))), path, fps=fps)
  return path


# Sim config settings this binary sets from flags of its own (not through --env_override).
OWN_SETTINGS = {"episode_length": "--episode_length", "impl": "--impl"}


def check_flags():
  """The parsed --env_override settings; app.UsageError for a bad flag, before any rollout."""
  unknown = [t for t in _TASKS.value if t not in sim.TASK_DOMAINS]
  if unknown or not _TASKS.value:
    raise app.UsageError("--tasks: unknown task(s) %s; choose from %s"
                         % (unknown, ", ".join(sim.TASK_DOMAINS)))
  flag_checks.at_least_one(_NUM_ENVS, _LENGTH, _CHUNK, _GIF_SIZE, _GIF_EVERY)
  try:
    overrides = sim.env.parse_overrides(_ENV_OVERRIDE.value)
  except ValueError as e:
    raise app.UsageError("--env_override: %s" % e) from e
  for name, flag in OWN_SETTINGS.items():
    if name in overrides:
      raise app.UsageError("--env_override=%s=...: rollout sets %s from %s; use that flag"
                           % (name, name, flag))
  try:
    gifs = [_GIF.value.format(task=t) for t in _TASKS.value] if _GIF.value else []
  except (KeyError, IndexError, ValueError) as e:
    raise app.UsageError("--gif=%r: its only {field} is {task} (%s)" % (_GIF.value, e)) from None
  for path, flag in [(_JSON.value, "--json_out")] + [(g, "--gif") for g in gifs]:
    output_paths.make_folder_for(path, flag)
  return overrides


def main(_):
  overrides = check_flags()
  results = {}
  for task in _TASKS.value:
    env = sim.make_env(task, impl=_IMPL.value, episode_length=_LENGTH.value, **overrides)
    t0 = time.time()
    success, rew, qpos, phase, grasp, held_z = rollout(
        env, jax.random.PRNGKey(_SEED.value), _NUM_ENVS.value, _LENGTH.value, _NOISE.value,
        _CHUNK.value)
    wall = time.time() - t0
    creep = expert.creep_mm_per_s(phase, grasp, held_z, env.config.control_dt)
    measured = creep[np.isfinite(creep)]
    results[task] = {
        "success_final": float(success[-1].mean()), "success_ever": float(success.max(0).mean()),
        "episodes": _NUM_ENVS.value, "episode_length": _LENGTH.value, "noise": _NOISE.value,
        "impl": env.impl, "wall_s": wall,
        "impratio": env.config.impratio, "solver_iterations": env.config.solver_iterations,
        "held_cube_creep_mm_per_s": {
            "median": float(np.median(measured)) if measured.size else None,
            "worst": float(np.min(measured)) if measured.size else None,
            "envs": int(measured.size)},
        "mean_return": {n: float(rew[:, :, i].sum(0).mean()) for i, n in enumerate(env.task_names)},
    }
    print("%-6s success at episode end %.3f, ever %.3f over %d episodes (%.0f s, impl=%s)"
          % (task, results[task]["success_final"], results[task]["success_ever"],
             _NUM_ENVS.value, wall, env.impl))
    if measured.size:
      print("       held cube creeps %.2f mm/s (median; worst %.2f) over %d carried envs"
            % (np.median(measured), np.min(measured), measured.size))
    if _GIF.value:
      try:
        path = write_gif(env, qpos, _GIF.value.format(task=task), _GIF_CAMERAS.value,
                         _GIF_SIZE.value, _GIF_EVERY.value)
        print("  wrote", path)
      except ImportError as e:
        print("  no GIF (renderer unavailable: %s)" % e)
  print(json.dumps(results))
  if _JSON.value:
    with open(_JSON.value, "w") as f:
      json.dump(results, f, indent=2)


if __name__ == "__main__":
  app.run(main)
