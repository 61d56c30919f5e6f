"""Learner updates/s alone (no envs, no replay): what one MPO + Retrace update costs.

  python experiments/benchmark_learner.py --task=lift --num_tasks=3,9,33 --num_samples=20,5

The training program's bottleneck with a population of seeds is the learner (BUILD_NOTES.md,
session 9). This times `learner.update` on a fixed random batch of the task's observation and
action sizes, `--updates_per_call` updates per jitted call (a `lax.scan`, as a training
iteration runs them), for every combination of K task heads (the auxiliary-task study has 4 or
32 tasks plus the main one) and E-step sample count. Each row: updates/s, ms per update,
compile seconds, peak GPU memory; appended as JSON lines to --json_out.
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

import itertools
import json
import time

from absl import app, flags

from repmatters import flag_checks
from repmatters import output_paths

# jax, MuJoCo and the learner (5-15 s to import) come after the flag checks: a bad flag fails at
# once (main imports them; the functions below run after it has).
_TASK = flags.DEFINE_string("task", "lift", "lift | stack | push | point_mass (observation and "
                            "action sizes)")
_NUM_TASKS = flags.DEFINE_list("num_tasks", ["0"], "task heads K to time (0: the task's own)")
_NUM_SAMPLES = flags.DEFINE_list("num_samples", ["20"], "E-step action samples to time")
_UPDATES = flags.DEFINE_integer("updates_per_call", 32, "updates per jitted call")
_CALLS = flags.DEFINE_integer("calls", 5, "timed calls per row (after one warm-up call)")
_OVERRIDE = flags.DEFINE_multi_string("override", [], "Config field overrides, name=value")
_JSON = flags.DEFINE_string("json_out", None, "append each result as a JSON line to this file")


def random_batch(key, example_obs, batch_size: int, length: int, num_tasks: int,
                 action_size: int):
  """A learner batch [B, L+1, ...] of random observations shaped like `example_obs`."""
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  keys = jax.random.split(key, len(example_obs) + 3)
  obs = {name: jax.random.normal(k, (batch_size, length) + x.shape, jnp.float32)
         for k, (name, x) in zip(keys, sorted(example_obs.items()))}
  shape = (batch_size, length)
  return {"obs": obs,
          "action": jax.random.uniform(keys[-3], shape + (action_size,), minval=-1, maxval=1),
          "log_prob": jax.random.normal(keys[-2], shape),
          "rewards": jax.random.uniform(keys[-1], shape + (num_tasks,)),
          "done": jnp.zeros(shape)}


def measure(config, example_obs, num_tasks: int, action_size: int, updates: int,
            calls: int) -> dict:
  """Updates/s of `updates`-update jitted calls of the learner with K = num_tasks heads."""
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  from repmatters import device_memory  # pylint: disable=g-import-not-at-top
  from repmatters.agents import learner as learner_lib  # pylint: disable=g-import-not-at-top
  if updates < 1 or calls < 1:
    raise ValueError("--updates_per_call and --calls must be >= 1")
  learner = learner_lib.make_learner(config, num_tasks, action_size)
  key = jax.random.PRNGKey(0)
  state = learner.init(key, example_obs)
  batch = random_batch(key, example_obs, config.batch_size, config.sequence_length + 1,
                       num_tasks, action_size)

  @jax.jit
  def run(state, key):
    def one(s, k):
      s, stats = learner.update(s, batch, k)
      return s, stats["critic_loss_total"]
    return jax.lax.scan(one, state, jax.random.split(key, updates))

  t0 = time.perf_counter()
  compiled = run.lower(state, key).compile()
  compile_s = time.perf_counter() - t0
  state, losses = compiled(state, key)   # warm-up
  jax.block_until_ready(losses)
  t0 = time.perf_counter()
  for i in range(calls):
    state, losses = compiled(state, jax.random.fold_in(key, i))
  jax.block_until_ready(losses)
  seconds = time.perf_counter() - t0
  if not bool(jnp.all(jnp.isfinite(losses))):
    raise FloatingPointError("the critic loss went non-finite on the random batch")
  return {"num_tasks": num_tasks, "num_samples": config.num_samples,
          "batch_size": config.batch_size, "sequence_length": config.sequence_length,
          "updates_per_s": calls * updates / seconds,
          "ms_per_update": 1e3 * seconds / (calls * updates), "compile_s": compile_s,
          "peak_gpu_memory_gib": device_memory.peak_gib(), "device": jax.devices()[0].device_kind}


def main(_):
  tasks = [int(k) for k in _NUM_TASKS.value]
  samples = [int(n) for n in _NUM_SAMPLES.value]
  if any(k < 0 for k in tasks) or any(n < 1 for n in samples):
    raise app.UsageError("--num_tasks must be >= 0 and --num_samples >= 1, got %s and %s"
                         % (tasks, samples))
  flag_checks.at_least_one(_UPDATES, _CALLS)
  output_paths.make_folder_for(_JSON.value)
  import jax  # pylint: disable=g-import-not-at-top
  import jax.numpy as jnp  # pylint: disable=g-import-not-at-top
  from repmatters.agents import experiment  # pylint: disable=g-import-not-at-top
  spec = experiment.Spec(task=_TASK.value, overrides=list(_OVERRIDE.value), physics="jax")
  config, env, inputs = experiment.build(spec)
  # Shapes only: nothing of the env runs.
  obs = jax.eval_shape(lambda k: inputs.observe(env.reset(k).obs), jax.random.PRNGKey(0))
  example_obs = jax.tree.map(lambda x: jnp.zeros(x.shape, jnp.float32), obs)
  own = len(inputs.task_names)
  action_size = int(env.action_size)
  print("%9s %11s %12s %12s %10s %8s" % ("num_tasks", "num_samples", "updates/s", "ms/update",
                                         "compile s", "GiB"))
  for k, n in itertools.product(tasks, samples):
    r = measure(config.replace(num_samples=n), example_obs, k or own, action_size,
                _UPDATES.value, _CALLS.value)
    r.update(task=spec.task, overrides=list(spec.overrides), action_size=action_size,
             obs_sizes={name: list(x.shape) for name, x in example_obs.items()})
    mem = r["peak_gpu_memory_gib"]
    print("%9d %11d %12.1f %12.2f %10.1f %8s" % (r["num_tasks"], n, r["updates_per_s"],
                                                 r["ms_per_update"], r["compile_s"],
                                                 "-" if mem is None else "%.1f" % mem))
    if _JSON.value:
      with open(_JSON.value, "a") as f:
        f.write(json.dumps(r) + "\n")


if __name__ == "__main__":
  app.run(main)
