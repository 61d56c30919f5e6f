"""Greedy evaluation of the newest checkpoint of a training workdir.

  python experiments/evaluate.py --workdir=/tmp/lift_state --num_envs=256 --gif=/tmp/lift.gif

Runs one episode per env with the mean action of each task's policy (the main task first),
prints and writes JSON (default <workdir>/eval_<env_steps>.json) with the success rate and the
mean return per task; --gif saves the cameras of one main-task episode. --scheduled runs the
main task's episodes through the learned SAC-Q table instead (greedy intention per segment).
"""

import repmatters  # noqa: F401  (sets XLA flags before jax is imported)

import json

from absl import app, flags

from repmatters.agents import runner

FLAGS = flags.FLAGS
flags.DEFINE_string("workdir", None, "training workdir")
flags.DEFINE_integer("num_envs", 64, "evaluation episodes per task")
flags.DEFINE_bool("all_tasks", True, "evaluate every task's policy, not only the main one")
flags.DEFINE_integer("seed", 1, "evaluation seed")
flags.DEFINE_string("gif", "", "write a GIF of one main-task episode here (needs cameras)")
flags.DEFINE_string("output", "", "JSON output path (default <workdir>/eval_<steps>.json)")
flags.DEFINE_bool("sample_actions", False,
                  "draw actions from the policy (as in training) instead of its mean")
flags.DEFINE_bool("scheduled", False,
                  "run the main task's episodes as SAC-Q acts: each segment's intention is the "
                  "one the checkpoint's scheduler table rates best given those run before")
flags.mark_flag_as_required("workdir")


def main(argv):
  del argv
  out = runner.run_evaluation(FLAGS.workdir, num_envs=FLAGS.num_envs, all_tasks=FLAGS.all_tasks,
                              seed=FLAGS.seed, gif_path=FLAGS.gif or None,
                              output=FLAGS.output or None,
                              sample_actions=FLAGS.sample_actions,
                              scheduled=FLAGS.scheduled)
  print(json.dumps(out, indent=1, sort_keys=True))


if __name__ == "__main__":
  app.run(main)
