"""Greedy evaluation of the newest checkpoint of a training workdir.

  python experiments/evaluate.py --workdir=/tmp/lift_state --num_envs=256 --gif=/tmp/lift.gif

Runs one episode per env with the mean action of each task's policy (the main task first),
prints and writes JSON (default <workdir>/eval_<env_steps>.json) with the success rate and the
mean return per task (and each task's success at every step, `success_by_step`); --gif saves
the cameras of one main-task episode, --plot draws the success by step. --scheduled runs the
main task's episodes through the learned SAC-Q table instead (greedy intention per segment);
--schedule=reach_yellow,match_positions,reach_green runs them through that fixed plan (one task
per segment, the last held to the end), with any scheduler, to see what a schedule would give.
"""

import repmatters  # noqa: F401  (sets XLA flags before jax is imported)

import copy
import json
import logging
import os

from absl import app, flags

from repmatters.agents import runner
from repmatters import quiet_logs

FLAGS = flags.FLAGS
flags.DEFINE_string("workdir", None, "training workdir")
flags.DEFINE_integer("num_envs", 64, "evaluation episodes per task")
flags.DEFINE_bool("all_tasks", True, "evaluate every task's policy, not only the main one")
flags.DEFINE_integer("seed", 1, "evaluation seed")
flags.DEFINE_string("gif", "", "write a GIF of one main-task episode here (needs cameras)")
flags.DEFINE_list("gif_cameras", [], "the GIF's cameras, side by side (e.g. front_left,"
                  "front_right,back_left), for a run whose policy sees no images (default: the "
                  "run's, front_left)")
flags.DEFINE_integer("gif_image_size", 0, "the GIF's image size in pixels, for a run whose policy "
                     "sees no images (0: the run's, 64)")
flags.DEFINE_string("output", "", "JSON output path (default <workdir>/eval_<steps>.json)")
flags.DEFINE_bool("sample_actions", False,
                  "draw actions from the policy (as in training) instead of its mean")
flags.DEFINE_bool("scheduled", False,
                  "run the main task's episodes as SAC-Q acts: each segment's intention is the "
                  "one the checkpoint's scheduler table rates best given those run before")
flags.DEFINE_list("schedule", None, "run the main task's episodes through this fixed plan: "
                  "task names, one per segment of switch_every steps (the last one holds to the "
                  "episode's end); not with --scheduled")
flags.DEFINE_integer("trace_envs", 0, "trace the first N envs of each evaluated task step by "
                     "step (TCP, green and yellow cube positions, grasp, fingers, actions, the "
                     "acting intention, every task's reward and, for generated tasks, the "
                     "representation's embedding) into <output>_trace.csv")
flags.DEFINE_multi_string("env_override", None, "evaluate with these sim settings (name=value, "
                          "e.g. impratio=10) set or replaced; the run's other settings stay")
flags.DEFINE_integer("max_envs_per_call", 0, "envs per jitted evaluation call (0: 16 on the "
                     "CPU, where larger batches can deadlock in jaxlib's LAPACK, all at once on "
                     "the GPU; < 0: all at once)")
flags.DEFINE_string("plot", "", "write a PNG of the main-task success at every step here")
flags.mark_flag_as_required("workdir")


def plot_success_by_step(out, path: str) -> None:
  """Fraction of episodes with main-task success at each step, one line per evaluated policy."""
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  fig, ax = plt.subplots(figsize=(7, 3.2))
  for name, task in out["tasks"].items():
    label = {"scheduled": "scheduled by the SAC-Q table",
             "fixed schedule": "schedule %s" % " > ".join(out.get("schedule", ()))}.get(
                 out["intentions"], "%s policy" % name)
    ax.plot(task["success_by_step"], label="%s (%s actions)" % (label, out["actions"]))
  ax.set_xlabel("episode step")
  ax.set_ylabel("%s success (fraction of %d envs)" % (out.get("main_task", "main-task"),
                                                      out["num_envs_per_task"]))
  ax.set_ylim(-0.02, 1.02)
  ax.grid(alpha=0.3)
  ax.legend(fontsize=8, loc="upper left")
  ax.set_title("%s env steps" % out.get("env_steps"), fontsize=9)
  fig.tight_layout()
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  fig.savefig(path, dpi=120)
  plt.close(fig)


def main(argv):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  del argv
  logging.getLogger().setLevel(logging.INFO)  # our progress lines (one per call on a CPU)
  out = runner.run_evaluation(FLAGS.workdir, num_envs=FLAGS.num_envs, all_tasks=FLAGS.all_tasks,
                              seed=FLAGS.seed, gif_path=FLAGS.gif or None,
                              output=FLAGS.output or None,
                              sample_actions=FLAGS.sample_actions,
                              scheduled=FLAGS.scheduled, trace_envs=FLAGS.trace_envs,
                              env_overrides=FLAGS.env_override,
                              max_envs_per_call=FLAGS.max_envs_per_call,
                              schedule=FLAGS.schedule, gif_cameras=FLAGS.gif_cameras,
                              gif_image_size=FLAGS.gif_image_size)
  if FLAGS.plot:
    plot_success_by_step(out, FLAGS.plot)
    out["plot"] = FLAGS.plot
  shown = copy.deepcopy(out)   # the per-step lists are in the JSON file, not on the terminal
  for task in shown.get("tasks", {}).values():
    task.pop("success_by_step", None)
  print(json.dumps(shown, indent=1, sort_keys=True))


if __name__ == "__main__":
  app.run(main)
