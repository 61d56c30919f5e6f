"""Trains the multi-task MPO agent (SAC-X style) on a repmatters domain.

  python experiments/train_agent.py --task=lift --inputs=state --scheduler=sacq_improved \
      --num_envs=1024 --total_env_steps=20000000 --workdir=/tmp/lift_state

Writes TensorBoard scalars (<workdir>/tb), episodes.csv (returns and success per task against
env steps and wall-clock), orbax checkpoints (<workdir>/checkpoints) and experiment.json.
Rerunning with the same workdir resumes from the newest checkpoint. `--override name=value`
sets any field of repmatters.agents.config.Config (e.g. --override=batch_size=256).
`--num_devices=N` shards envs, replay and learner batch over N local devices (default: all; 1 is
the single-device program); num_envs and batch_size must be multiples of N. `--num_seeds=P`
trains seeds --seed .. --seed+P-1 as one program on one device
(repmatters.agents.population: the P seeds share every kernel launch, their envs one batch
of P x num_envs worlds), each seed logging and
checkpointing in its own workdir (`--workdir=runs/lift_seed{seed}`). In a multi-host job
(JAX_COORDINATOR_ADDRESS + JAX_NUM_PROCESSES + JAX_PROCESS_ID, or SLURM / Open MPI with several
tasks) jax.distributed.initialize() runs first and the devices of every host are used.
"""

import repmatters  # noqa: F401  (sets XLA flags before jax is imported)

import json
import logging

from absl import app, flags

from repmatters.agents import runner
from repmatters.agents import sharding
from repmatters.agents import spec_flags
from repmatters import quiet_logs
from repmatters import stop_signals

FLAGS = flags.FLAGS
spec_flags.define()  # --task, --inputs, ... --physics: the run's experiment.Spec
flags.DEFINE_integer("total_env_steps", 10_000_000, "env steps over all envs")
flags.DEFINE_string("workdir", "runs/{task}_{inputs}_{scheduler}_seed{seed}",
                    "output and checkpoint directory ({task}, {inputs}, {scheduler}, {seed} are "
                    "filled in); re-running on the same workdir resumes")
flags.DEFINE_float("checkpoint_every_s", 300.0, "seconds between checkpoints")
flags.DEFINE_float("stop_after_s", 0.0, "checkpoint and stop by this many seconds from launch "
                   "(build and compile included; 0: never): no chunk starts that would end past "
                   "it, judged by the last chunk of its kind (evaluating or not); "
                   "with it set, a due in-training evaluation checkpoints first and is skipped "
                   "once the run is past its stop")
flags.DEFINE_integer("eval_every_chunks", 0, "greedy main-task evaluation every N chunks (0: off)")
flags.DEFINE_integer("eval_from_env_steps", 0, "skip the in-training evaluations before this "
                     "many env steps (needs --eval_every_chunks)")
flags.DEFINE_float("stop_at_success", 0.0, "stop (saved) once an in-training evaluation's "
                  "main-task success at the episode's end reaches this (the scheduled "
                  "evaluation under sacq / sacq_improved, greedy under uniform; needs "
                  "--eval_every_chunks; 0: off)")
flags.DEFINE_bool("save_replay", True, "checkpoint the replay contents (else refill on resume)")
flags.DEFINE_bool("progress", True, "show a progress bar")
flags.DEFINE_integer("num_devices", 0, "devices to shard training over (0: all)")
flags.DEFINE_string("warm_start", "", "start a new workdir from this warm start (.npz of "
                    "experiments/export_warm_start.py: params, duals, normaliser, scheduler "
                    "tables, counters); with --num_seeds=N, N files separated by commas, one "
                    "per seed in order; ignored when the workdir has a checkpoint")
flags.DEFINE_integer("num_seeds", 1, "train seeds --seed .. --seed+N-1 together as one "
                     "program on one device, their envs stepped as one batch (--workdir must "
                     "contain {seed}: one workdir per seed)")


def workdir_from_flags(seed_offset: int = 0) -> str:
  try:
    return FLAGS.workdir.format(task=FLAGS.task, inputs=FLAGS.inputs, scheduler=FLAGS.scheduler,
                                seed=FLAGS.seed + seed_offset)
  except (KeyError, IndexError, ValueError) as e:
    raise app.UsageError("--workdir=%r: its {fields} may be only {task}, {inputs}, {scheduler} "
                         "and {seed} (%s: %s)" % (FLAGS.workdir, type(e).__name__, e)) from None


def workdirs_from_flags():
  """The workdir, or with --num_seeds > 1 one per seed (the {seed} field of --workdir)."""
  if FLAGS.num_seeds < 1:
    raise app.UsageError("--num_seeds must be >= 1, got %d" % FLAGS.num_seeds)
  if FLAGS.num_seeds == 1:
    return workdir_from_flags()
  if "{seed}" not in FLAGS.workdir:
    raise app.UsageError("--num_seeds=%d needs a {seed} field in --workdir (one workdir per "
                         "seed), got %r" % (FLAGS.num_seeds, FLAGS.workdir))
  if FLAGS.num_devices > 1:
    raise app.UsageError("--num_seeds > 1 trains on one device; drop --num_devices=%d"
                         % FLAGS.num_devices)
  return [workdir_from_flags(k) for k in range(FLAGS.num_seeds)]


def main(argv):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  del argv
  logging.getLogger().setLevel(logging.INFO)
  sharding.maybe_initialize_distributed()
  summary = runner.run_training(
      spec_flags.spec_from_flags(), workdirs_from_flags(), FLAGS.total_env_steps,
      checkpoint_every_s=FLAGS.checkpoint_every_s, stop_after_s=FLAGS.stop_after_s,
      eval_every_chunks=FLAGS.eval_every_chunks, progress=FLAGS.progress,
      save_replay=FLAGS.save_replay, num_devices=FLAGS.num_devices,
      warm_start=[p for p in FLAGS.warm_start.split(",") if p],
      stop_at_success=FLAGS.stop_at_success,
      eval_from_env_steps=FLAGS.eval_from_env_steps)
  print(json.dumps(summary, indent=1, sort_keys=True))
  # Stopped by Ctrl-C / SIGTERM after saving: the shell's code for it, so that a script (and
  # run_sweep) sees an interrupted run, which the same command resumes.
  return stop_signals.exit_code(summary.get("stopped_by"))


if __name__ == "__main__":
  app.run(main)
