"""Env-steps/s of the batched basket env (physics, controller, rewards; no rendering).

  python experiments/benchmark_env.py --task=lift --num_envs=4096 --steps=100 --impl=jax

Each env-step is one full 20 Hz control step (controller + `control_dt / timestep` physics
substeps + observation + rewards). Random actions; one compile, one warm-up run, then `--repeats`
timed runs of a jitted `lax.scan` over `--steps` steps.
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

import json
import time

from absl import app, flags

from repmatters import flag_checks
from repmatters import output_paths

# jax and MuJoCo (5-15 s to import) come in main, after the flag checks: a bad flag fails at once.
_TASK = flags.DEFINE_string("task", "lift", "task domain: lift | push | stack")
_NUM_ENVS = flags.DEFINE_integer("num_envs", 4096, "parallel envs")
_STEPS = flags.DEFINE_integer("steps", 100, "env steps per timed run")
_IMPL = flags.DEFINE_enum("impl", "auto", ["auto", "jax", "warp"], "MJX backend")
_REPEATS = flags.DEFINE_integer("repeats", 2, "timed runs")
_TIMESTEP = flags.DEFINE_float("timestep", None, "override the physics timestep")
_ITERATIONS = flags.DEFINE_integer("solver_iterations", None, "override solver iterations")
_IMPRATIO = flags.DEFINE_float("impratio", None, "override the contacts' impratio")
_JSON = flags.DEFINE_string("json_out", None, "append the result as a JSON line to this file")


def main(_):
  flag_checks.at_least_one(_NUM_ENVS, _STEPS, _REPEATS)
  output_paths.make_folder_for(_JSON.value)
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  from repmatters import sim  # pylint: disable=g-import-not-at-top
  if _TASK.value not in sim.TASK_DOMAINS:
    raise app.UsageError("--task=%s: not a task domain (%s)" % (_TASK.value,
                                                               " | ".join(sim.TASK_DOMAINS)))
  overrides = {}
  if _TIMESTEP.value:
    overrides["timestep"] = _TIMESTEP.value
  if _ITERATIONS.value:
    overrides["solver_iterations"] = _ITERATIONS.value
  if _IMPRATIO.value:
    overrides["impratio"] = _IMPRATIO.value
  env = sim.make_env(_TASK.value, impl=_IMPL.value, **overrides)
  n, steps = _NUM_ENVS.value, _STEPS.value

  @jax.jit
  def run(state, key):
    def body(s, k):
      a = jax.random.uniform(k, (n, env.action_size), minval=-1.0, maxval=1.0)
      s = jax.vmap(env.step)(s, a)
      return s, s.reward
    return jax.lax.scan(body, state, jax.random.split(key, steps))

  t0 = time.perf_counter()
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), n))
  jax.block_until_ready(state)
  t_reset = time.perf_counter() - t0
  t0 = time.perf_counter()
  compiled = run.lower(state, jax.random.PRNGKey(1)).compile()
  t_compile = time.perf_counter() - t0
  state, r = compiled(state, jax.random.PRNGKey(2))
  jax.block_until_ready(r)
  times = []
  for i in range(_REPEATS.value):
    t0 = time.perf_counter()
    state, r = compiled(state, jax.random.PRNGKey(3 + i))
    jax.block_until_ready(r)
    times.append(time.perf_counter() - t0)
  best = min(times)
  result = {
      "benchmark": "env", "task": _TASK.value, "impl": env.impl, "num_envs": n, "steps": steps,
      "substeps": env.n_substeps, "timestep": env.config.timestep,
      "solver_iterations": env.config.solver_iterations, "impratio": env.config.impratio,
      "env_steps_per_s": n * steps / best, "physics_steps_per_s": n * steps * env.n_substeps / best,
      "compile_s": t_compile, "reset_s": t_reset, "device": str(jax.devices()[0].device_kind),
      "jax": jax.__version__, "nan_envs": int(jnp.sum(state.metrics["nan_physics"])),
  }
  print(json.dumps(result))
  print("%s impl=%s envs=%d: %.0f env-steps/s (%.0f physics steps/s), compile %.1f s"
        % (result["task"], env.impl, n, result["env_steps_per_s"], result["physics_steps_per_s"],
           t_compile))
  if _JSON.value:
    with open(_JSON.value, "a") as f:
      f.write(json.dumps(result) + "\n")


if __name__ == "__main__":
  app.run(main)
