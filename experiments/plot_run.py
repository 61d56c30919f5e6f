"""Learning curves of one or more train_agent workdirs (PNG + PDF).

  python experiments/plot_run.py --workdirs=runs/lift,runs/push --out=docs/figures/agents

Per workdir, against env steps (top row) and wall-clock (bottom row): the main task's success
at the end of training episodes and at any step (episodes.csv, the paper's measure: episodes
of the acting envs, scheduler on), the success of envs pinned to the main task (when trained
with main_task_fraction > 0), greedy main-task evaluation success and the scheduled evaluation's
(the intentions the SAC-Q table rates best, as evaluate.py --scheduled; both in chunks.csv,
written when train_agent ran with --eval_every_chunks). Labels default to the task names.
"""

import json
import os
import sys
from typing import List

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  pylint: disable=wrong-import-position
from absl import app, flags  # noqa: E402  pylint: disable=wrong-import-position

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
  sys.path.insert(0, HERE)
from plot import count_column, read_columns, read_pooled, save_figure  # noqa: E402  pylint: disable=wrong-import-position

FLAGS = flags.FLAGS
CURVES = (("episodes.csv", "success", "training episodes: success at end", "-"),
          ("episodes.csv", "success_any", "training episodes: success at any step", ":"),
          ("episodes.csv", "pinned_success",
           "envs pinned to the main task (sampled actions): success at end", "-."),
          ("chunks.csv", "eval/success", "greedy evaluation: success at end", "--"),
          ("chunks.csv", "eval/scheduled_success",
           "scheduled evaluation (SAC-Q table, greedy actions): success at end", (0, (1, 3, 4, 3))))


def run_label(workdir: str) -> str:
  path = os.path.join(workdir, "experiment.json")
  if os.path.exists(path):
    with open(path) as f:
      spec = json.load(f)
    spec = spec if "task" in spec else spec.get("spec", {})
    if spec.get("task"):
      return "%s (%s inputs)" % (spec["task"], spec.get("inputs", "state"))
  return os.path.basename(os.path.normpath(workdir))


def read_curves(workdir: str):
  """[(what, style, column, columns)] of the CURVES that `workdir` has rows of."""
  found = []
  for filename, column, what, style in CURVES:
    path, names = os.path.join(workdir, filename), ["env_steps", "wall_clock_s", column]
    if filename == "episodes.csv":  # rows of few episodes pooled (plot.pool_rows)
      cols = read_pooled(path, names, count_column(column))
    else:
      cols = read_columns(path, names)
    if cols:
      found.append((what, style, column, cols))
  return found


def why_empty(workdir: str) -> str:
  """Why `workdir` has no curve to draw, in words that name it."""
  if os.path.exists(os.path.join(workdir, "episodes.csv")):
    return ("%s has no episodes yet (its episodes.csv has no rows; train_agent adds them as "
            "episodes end)" % workdir)
  if os.path.exists(os.path.join(workdir, "experiment.json")):
    return "%s has no episodes yet (launched, but no episodes.csv written)" % workdir
  return "%s has no episodes.csv or chunks.csv: is it a train_agent workdir?" % workdir


def plot(workdirs: List[str], labels: List[str], out: str, title: str = "") -> List[str]:
  """Draws the figure; returns the written paths. Raises if no workdir has any curve."""
  runs = [(label, read_curves(workdir)) for workdir, label in zip(workdirs, labels)]
  drawn = sum(len(curves) for _, curves in runs)
  if not drawn:
    raise ValueError("no episodes.csv or chunks.csv curve in %s" % workdirs)
  legend_h = 0.16 * drawn + 0.2  # the legend's panel below, sized to the curves drawn
  fig, (*axes, legend_ax) = plt.subplots(3, 1, figsize=(7, 7 + legend_h),
                                         gridspec_kw={"height_ratios": [3.5, 3.5, legend_h]})
  colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
  for i, (label, curves) in enumerate(runs):
    for what, style, column, cols in curves:
      for ax, x in zip(axes, (cols["env_steps"] / 1e6, cols["wall_clock_s"] / 60.0)):
        ax.plot(x, cols[column], linestyle=style, color=colours[i % len(colours)],
                label="%s, %s" % (label, what))
  axes[0].set_xlabel("env steps (millions)")
  axes[1].set_xlabel("wall-clock (minutes, from the first launch)")
  for ax in axes:
    ax.set_ylabel("main-task success")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
  legend_ax.axis("off")
  legend_ax.legend(*axes[0].get_legend_handles_labels(), fontsize=7, loc="center", frameon=False)
  if title:
    axes[0].set_title(title, fontsize=9)
  return save_figure(fig, out, dpi=120)


def main(argv):
  del argv
  workdirs = list(FLAGS.workdirs)
  labels = list(FLAGS.labels) or [run_label(w) for w in workdirs]
  if len(labels) != len(workdirs):
    raise app.UsageError("--labels needs one label per workdir: %d labels for %d workdirs (the "
                         "list is comma-separated, so a label cannot hold a comma)"
                         % (len(labels), len(workdirs)))
  for w in workdirs:
    if not os.path.isdir(w):
      raise app.UsageError("%s is not a directory" % w)
  empty = [w for w in workdirs if not read_curves(w)]
  if len(empty) == len(workdirs):
    print("nothing to plot: %s" % "; ".join(why_empty(w) for w in empty))
    return 1
  for w in empty:
    print("left out: %s" % why_empty(w))
  for p in plot(workdirs, labels, FLAGS.out, FLAGS.title):
    print("wrote", p)
  return 0


if __name__ == "__main__":
  flags.DEFINE_list("workdirs", None, "train_agent workdirs (comma-separated)", required=True)
  flags.DEFINE_list("labels", [], "one label per workdir, comma-separated (default: task and "
                    "inputs)")
  flags.DEFINE_string("out", "docs/figures/agents", "output path without extension")
  flags.DEFINE_string("title", "", "figure title")
  app.run(main)
