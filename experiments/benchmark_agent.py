"""Env-steps/s and learner updates/s of the training program, alone or as a population.

  python experiments/benchmark_agent.py --task=lift --num_seeds=1,2,4,8 --chunks=3
  python experiments/benchmark_agent.py --task=lift --inputs=pixels --num_seeds=1
  python experiments/benchmark_agent.py --task=lift --num_seeds=1 --acting_shapes=256x16,1024x4

With --acting_shapes, each NxU (N envs per member acting U steps per iteration) is built and
timed at every population size in turn, in place of --num_envs and the config's unroll_length.
256x16 and 1024x4 both make 4,096 env steps and the same learner updates per iteration; where
one run's acting is bound by kernel latency (as session 9's H100 rows suggest), the wider,
shorter unroll buys env-steps/s at the same replay ratio.

For each population size P (train_agent --num_seeds=P: P seeds in one program, their envs
stepped as one batch) the training program is compiled, run for warm-up chunks (until the
replay is warm and the learner runs) and then `--chunks` timed chunks. Reports per member and in
all (P x per member) env-steps/s and updates/s, compile time and peak GPU memory. No
checkpoints, no logging: the figures are the program's own.
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

import dataclasses
import json
import time

from absl import app, flags
import jax
import jax.numpy as jnp

from repmatters import device_memory
from repmatters import flag_checks
from repmatters import output_paths
from repmatters.agents import experiment
from repmatters.agents import population
from repmatters.agents import spec_flags
from repmatters.agents import train as train_lib
from repmatters import quiet_logs

spec_flags.define(num_envs_help="parallel envs per member")  # as train_agent.py's
_SEEDS = flags.DEFINE_list("num_seeds", ["1", "2", "4"], "population sizes to time")
_CHUNKS = flags.DEFINE_integer("chunks", 3, "timed chunks per population size")
_JSON = flags.DEFINE_string("json_out", None, "append each result as a JSON line to this file")
_SHAPES = flags.DEFINE_list("acting_shapes", [], "NxU pairs (envs per member x unroll_length), "
                            "each timed in turn in place of --num_envs and the config's "
                            "unroll_length; empty: those")


def parse_acting_shapes(values) -> list:
  """['1024x4', ...] -> [(1024, 4), ...]; ValueError naming a value that is not NxU, N, U >= 1."""
  shapes = []
  for value in values:
    parts = value.lower().split("x")
    if len(parts) != 2 or not all(p.strip().isdigit() for p in parts) or min(
        int(p) for p in parts) < 1:
      raise ValueError("--acting_shapes value %r is not NxU with N, U >= 1 (e.g. 1024x4)"
                       % value)
    shapes.append((int(parts[0]), int(parts[1])))
  return shapes


def measure(trainer, size: int, chunks: int, seed: int = 0) -> dict:
  """Times `chunks` chunks of a population of `size` (size 1: the plain program) of seeds
  seed .. seed + size - 1."""
  if chunks < 1:
    raise ValueError("--chunks must be >= 1, got %d" % chunks)
  if size == 1:   # the plain program, as train_agent runs one seed
    program, keys = trainer, jax.random.PRNGKey(seed)
  else:
    program = population.make_population(trainer, size)
    keys = jnp.stack([jax.random.PRNGKey(seed + s) for s in range(size)])
  first = lambda x: int(jnp.ravel(x)[0])
  t0 = time.perf_counter()
  state = program.init(keys)
  compiled = program.chunk.lower(state).compile()
  compile_s = time.perf_counter() - t0
  # Warm-up chunks until the learner runs in every member (the replay has min_replay_steps).
  # learner_active (not num_updates) also ends the warm-up of updates_per_iteration=0, the
  # acting-only program whose time, beside the full one's, splits a chunk into acting and learning.
  warmup = 0
  while True:
    state, metrics = compiled(state)
    warmup += 1
    if float(jnp.min(metrics["learner_active"][..., -1])) > 0 or warmup >= 50:
      break
  jax.block_until_ready(state)
  steps0, updates0 = first(state.env_steps), first(state.learner.num_updates)
  t0 = time.perf_counter()
  for _ in range(chunks):
    state, metrics = compiled(state)
  jax.block_until_ready(metrics)
  seconds = time.perf_counter() - t0
  steps = first(state.env_steps) - steps0
  updates = first(state.learner.num_updates) - updates0
  return {"num_seeds": size, "num_envs_per_member": trainer.config.num_envs,
          "env_steps_per_s_per_member": steps / seconds,
          "env_steps_per_s": size * steps / seconds,
          "updates_per_s_per_member": updates / seconds,
          "updates_per_s": size * updates / seconds,
          "timed_chunks": chunks, "timed_s": seconds, "warmup_chunks": warmup,
          "compile_s": compile_s, "peak_gpu_memory_gib": device_memory.peak_gib(),
          "xla_pool_gib": device_memory.pool_gib(),
          "process_gpu_memory_gib": device_memory.process_gib(),
          "device": jax.devices()[0].device_kind}


def main(_):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  sizes = [int(s) for s in _SEEDS.value]
  if any(s < 1 for s in sizes):
    raise app.UsageError("--num_seeds values must be >= 1, got %s" % sizes)
  flag_checks.at_least_one(_CHUNKS)
  output_paths.make_folder_for(_JSON.value)
  spec = spec_flags.spec_from_flags()
  try:
    shapes = parse_acting_shapes(_SHAPES.value)
  except ValueError as e:
    raise app.UsageError(str(e))
  specs = [spec] if not shapes else [
      dataclasses.replace(spec, num_envs=n, overrides=list(spec.overrides) + [
          "unroll_length=%d" % u]) for n, u in shapes]
  print("%9s %9s %14s %18s %12s %18s %10s %8s %9s %8s" % (
      "num_seeds", "envs x U", "env-steps/s", "per member", "updates/s", "per member",
      "compile s", "GiB", "proc GiB", "physics"))
  for spec in specs:
    config, env, inputs = experiment.build(spec)
    trainer = train_lib.make_train(config, env, inputs)
    shape = "%dx%d" % (config.num_envs, config.unroll_length)
    for size in sizes:
      r = measure(trainer, size, _CHUNKS.value, spec.seed)
      r.update(task=spec.task, inputs=spec.inputs, cameras=list(spec.cameras),
               image_size=spec.image_size, overrides=list(spec.overrides),
               unroll_length=config.unroll_length,
               physics=getattr(trainer.env, "impl", None),
               steps_per_chunk=trainer.steps_per_chunk)
      mem, proc = r["peak_gpu_memory_gib"], r["process_gpu_memory_gib"]
      print("%9d %9s %14.0f %18.0f %12.1f %18.1f %10.1f %8s %9s %8s" % (
          size, shape, r["env_steps_per_s"], r["env_steps_per_s_per_member"],
          r["updates_per_s"], r["updates_per_s_per_member"], r["compile_s"],
          "-" if mem is None else "%.1f" % mem, "-" if proc is None else "%.1f" % proc,
          r["physics"] or "-"))
      if _JSON.value:
        with open(_JSON.value, "a") as f:
          f.write(json.dumps(r) + "\n")

if __name__ == "__main__":
  app.run(main)
