"""Renderer throughput: camera-frames/s alone, env-steps/s with physics, peak GPU memory.

  python experiments/benchmark_render.py --num_envs=4096 --image_size=64 \
      --cameras=front_left --backend=jax
  python experiments/benchmark_render.py --num_envs=4096 --cameras=3 --backend=warp

1. Renderer alone: a jitted vmap of the renderer over `num_envs` random basket states
   (env resets), timed over --repeats calls; prints camera-frames/s (num_envs x cameras
   per call) returning the whole Frame and returning RGB only.
2. Physics + rendering: `--steps` env steps (`repmatters.sim.make_env`, 10 physics
   substeps per 20 Hz step, random actions) in one jitted lax.scan, rendering every step
   (an RGB checksum is carried so nothing is dead code); prints env-steps/s, and the
   same scan without rendering for reference.
With --chunk=K the batch is rendered K envs at a time (lax.map over num_envs / K chunks,
vmap inside) to cap the renderer's memory; the Warp render context is then made for K
worlds. Peak device memory comes from jax's memory_stats (GPU only). The last line is a
one-line summary; --json_out appends the numbers as one JSON line.
"""

import repmatters  # noqa: F401  (sets XLA flags before jax)

import json
import time

from absl import app
from absl import flags

from repmatters import flag_checks
from repmatters import output_paths

# jax, MuJoCo and the renderer (5-15 s to import) come after the flag checks: a bad flag fails at
# once (main imports them; the functions below run after it has).

_NUM_ENVS = flags.DEFINE_integer("num_envs", 4096, "batch size (envs)")
_IMAGE_SIZE = flags.DEFINE_integer("image_size", 64, "square image size")
_CAMERAS = flags.DEFINE_string("cameras", "front_left",
                               "comma-separated camera names, or a count N (first N cameras)")
_SHADOWS = flags.DEFINE_bool("shadows", False, "hard shadows")
_BACKEND = flags.DEFINE_enum("backend", "jax", ["auto", "jax", "warp"], "renderer backend")
_LAYOUT = flags.DEFINE_enum("layout", "dense", ["dense", "unrolled"], "JAX ray-cast layout")
_STEPS = flags.DEFINE_integer("steps", 20, "env steps in the physics + render scan")
_REPEATS = flags.DEFINE_integer("repeats", 10, "timed renderer-only calls")
_CHUNK = flags.DEFINE_integer("chunk", 0, "render this many envs at a time (0: all at once)")
_IMPL = flags.DEFINE_enum("impl", "auto", ["auto", "jax", "warp"], "physics implementation")
_PHYSICS = flags.DEFINE_bool("physics", True, "also time physics + rendering")
_SEED = flags.DEFINE_integer("seed", 0, "random seed")
_JSON_OUT = flags.DEFINE_string("json_out", "", "append one JSON line of results to this file")


def _camera_names():
  from repmatters.sim import scene  # pylint: disable=g-import-not-at-top
  spec = _CAMERAS.value.strip()
  if spec.isdigit():
    return scene.CAMERA_NAMES[:int(spec)]
  return tuple(c.strip() for c in spec.split(",") if c.strip())


def _peak_memory() -> str:
  import jax  # pylint: disable=g-import-not-at-top
  from repmatters import device_memory  # pylint: disable=g-import-not-at-top
  dev = jax.devices()[0]
  if dev.platform != "gpu":
    return "n/a (%s)" % dev.platform
  peak = device_memory.peak_gib()
  return "n/a" if peak is None else "%.2f GiB" % peak


def _chunked(fn, num_envs: int, chunk: int):
  """vmap(fn) over a batch, or lax.map over chunks of `chunk` envs of vmap(fn).

  Chunks are cut from render.Poses (MJX-Warp Data cannot be split per world).
  """
  import jax  # pylint: disable=g-import-not-at-top
  from repmatters import render  # pylint: disable=g-import-not-at-top
  vfn = jax.vmap(fn, in_axes=(None, 0))
  if not chunk or chunk >= num_envs:
    return vfn
  if num_envs % chunk:
    raise ValueError("--num_envs must be a multiple of --chunk")

  def run(mx, data):
    poses = render.Poses.from_data(data)
    split = jax.tree.map(lambda x: x.reshape((num_envs // chunk, chunk) + x.shape[1:]), poses)
    out = jax.lax.map(lambda d: vfn(mx, d), split)
    return jax.tree.map(lambda x: x.reshape((num_envs,) + x.shape[2:]), out)

  return run


def _time(fn, *args, repeats: int):
  import jax  # pylint: disable=g-import-not-at-top
  out = fn(*args)
  jax.block_until_ready(out)
  t = time.perf_counter()
  for _ in range(repeats):
    out = fn(*args)
  jax.block_until_ready(out)
  return (time.perf_counter() - t) / repeats


def main(argv):
  del argv
  flag_checks.at_least_one(_NUM_ENVS, _IMAGE_SIZE, _STEPS, _REPEATS)
  output_paths.make_folder_for(_JSON_OUT.value)
  import jax  # pylint: disable=g-import-not-at-top
  from repmatters import render  # pylint: disable=g-import-not-at-top
  from repmatters import sim  # pylint: disable=g-import-not-at-top
  n, size = _NUM_ENVS.value, _IMAGE_SIZE.value
  cams = _camera_names()
  chunk = _CHUNK.value
  env = sim.make_env("lift", impl=None if _IMPL.value == "auto" else _IMPL.value)
  worlds = chunk if chunk and chunk < n else n
  renderer = render.make_renderer(env.mj_model, cameras=cams, height=size, width=size,
                                  shadows=_SHADOWS.value, backend=_BACKEND.value,
                                  num_worlds=worlds, layout=_LAYOUT.value)
  print("device %s | physics impl %s | renderer %s%s | envs %d | cameras %s | %dx%d | "
        "shadows %s | chunk %s" % (jax.devices()[0].device_kind, env.impl, renderer.backend,
                                   "/" + _LAYOUT.value if renderer.backend == "jax" else "",
                                   n, ",".join(cams), size, size, _SHADOWS.value,
                                   chunk or "none"))
  t0 = time.perf_counter()
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(_SEED.value), n))
  jax.block_until_ready(state)
  print("reset (compile + run): %.1f s" % (time.perf_counter() - t0))
  mx = env.mjx_model
  frames = n * len(cams)

  # 1. renderer alone
  render_all = jax.jit(_chunked(lambda m, d: renderer.render(m, d)[0], n, chunk))
  render_rgb = jax.jit(_chunked(lambda m, d: renderer.render(m, d)[0].rgb, n, chunk))
  t0 = time.perf_counter()
  jax.block_until_ready(render_all(mx, state.data))
  print("renderer compile + first call: %.1f s" % (time.perf_counter() - t0))
  result = {"device": jax.devices()[0].device_kind, "backend": renderer.backend,
            "layout": _LAYOUT.value if renderer.backend == "jax" else None,
            "physics_impl": env.impl, "num_envs": n, "cameras": list(cams), "image_size": size,
            "shadows": _SHADOWS.value, "chunk": chunk}
  dt = _time(render_all, mx, state.data, repeats=_REPEATS.value)
  result["frames_per_s"] = frames / dt
  print("renderer alone (rgb+depth+seg): %.3f ms per call, %.0f camera-frames/s"
        % (dt * 1e3, frames / dt))
  dt = _time(render_rgb, mx, state.data, repeats=_REPEATS.value)
  result["frames_per_s_rgb_only"] = frames / dt
  print("renderer alone (rgb only):      %.3f ms per call, %.0f camera-frames/s"
        % (dt * 1e3, frames / dt))
  result["peak_memory_renderer"] = _peak_memory()
  print("peak device memory after renderer: %s" % result["peak_memory_renderer"])

  if _PHYSICS.value:
    _physics(env, renderer, state, result)
  print("summary: %s %s | %d envs x %d cams %dpx | %.0f camera-frames/s (renderer) | "
        "%s env-steps/s physics+render | %s physics only | peak %s"
        % (renderer.backend, result["layout"] or "", n, len(cams), size, result["frames_per_s"],
           "%.0f" % result["steps_per_s_render"] if "steps_per_s_render" in result else "-",
           "%.0f" % result["steps_per_s_physics"] if "steps_per_s_physics" in result else "-",
           result.get("peak_memory", result["peak_memory_renderer"])))
  if _JSON_OUT.value:
    with open(_JSON_OUT.value, "a") as f:
      f.write(json.dumps(result) + "\n")


def _physics(env, renderer, state, result):
  """Times env steps with and without rendering in one jitted lax.scan."""
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  n, chunk = _NUM_ENVS.value, _CHUNK.value
  mx = env.mjx_model

  # 2. physics + rendering in one scan
  step = jax.vmap(env.step)
  carry_data = not (chunk and chunk < n)  # chunks render Poses: nothing to carry

  def render_step(m, data):
    if not carry_data:
      return _chunked(lambda m, d: renderer.render(m, d)[0].rgb, n, chunk)(m, data), data
    frame, data = jax.vmap(renderer.render, in_axes=(None, 0))(m, data)
    return frame.rgb, data  # the Data mjx.render returns (warp) is carried on

  def rollout(state, key, with_render: bool):
    def body(carry, _):
      state, key, acc = carry
      key, sub = jax.random.split(key)
      action = jax.random.uniform(sub, (n, env.action_size), minval=-1.0, maxval=1.0)
      state = step(state, action)
      if with_render:
        rgb, data = render_step(mx, state.data)
        state = state.replace(data=data)
        acc = acc + jnp.sum(rgb.astype(jnp.int32))
      return (state, key, acc), None

    (state, key, acc), _ = jax.lax.scan(body, (state, key, jnp.zeros((), jnp.int32)), None,
                                        length=_STEPS.value)
    return state, acc

  key = jax.random.PRNGKey(_SEED.value + 1)
  for with_render in (False, True):
    fn = jax.jit(lambda s, k, r=with_render: rollout(s, k, r))
    t0 = time.perf_counter()
    jax.block_until_ready(fn(state, key))
    compile_s = time.perf_counter() - t0
    dt = _time(fn, state, key, repeats=1)
    label = "physics + render" if with_render else "physics only    "
    result["steps_per_s_render" if with_render else "steps_per_s_physics"] = n * _STEPS.value / dt
    print("%s: %.0f env-steps/s (%d steps x %d envs in %.3f s; compile+first %.1f s)"
          % (label, n * _STEPS.value / dt, _STEPS.value, n, dt, compile_s))
  result["peak_memory"] = _peak_memory()
  print("peak device memory: %s" % result["peak_memory"])


if __name__ == "__main__":
  app.run(main)
