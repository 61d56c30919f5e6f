"""What each intention of a run does, from an `evaluate.py --all_tasks --trace_envs=N` trace.

  python experiments/evaluate.py --workdir=W --all_tasks --trace_envs=8 --output=/tmp/e.json
  python experiments/plot_intentions.py --trace=/tmp/e_trace.csv --out=docs/figures/intentions

Per intention (the traced envs that ran its policy for the whole episode): its own task's mean
reward per step and every task's, each embedding dimension's mean (generated tasks) and the
fraction of steps at exactly 0 in every dimension (an empty colour mask: the literal formula's
value), the green cube's height above its resting height (mean, max, and the fraction of steps
above 3 cm, where `lift_green` starts to pay), how far it moved on the floor from where it
started, how often the gripper holds it, and the TCP's distance to it: `<out>.json`, and a line
per intention on the terminal. `<out>.png` draws, per intention, the median over its envs of
each embedding dimension and of the green cube's height, and (where any is) the fraction of
its envs whose embedding is all 0, against the step.
"""

import csv
import gzip
import json
import os

import numpy as np
from absl import app, flags

from repmatters.sim import scene

FLAGS = flags.FLAGS
flags.DEFINE_string("trace", None, "an evaluate.py trace CSV (.csv or .csv.gz) with the "
                    "intention column (evaluate.py since 2026-12-25)")
flags.DEFINE_string("out", None, "output prefix: <out>.json and <out>.png")
flags.mark_flags_as_required(["trace", "out"])


def read(path):
  """A trace CSV -> its columns as [T, E] arrays; ValueError for one without intentions."""
  with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
    rows = list(csv.DictReader(f))
  if not rows:
    raise ValueError("%s has no rows" % path)
  if "intention" not in rows[0]:
    raise ValueError("%s has no 'intention' column: a trace from evaluate.py before 2026-12-25, "
                     "which traced the main task alone; trace again" % path)
  cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
  steps, envs = int(cols["step"].max()) + 1, int(cols["env"].max()) + 1
  return {k: v.reshape(steps, envs) for k, v in cols.items()}  # [T, E]


def summarise(t, task_names):
  z_keys = sorted((k for k in t if k.startswith("z_")), key=lambda k: int(k[2:]))
  z = np.stack([t[k] for k in z_keys], -1) if z_keys else np.zeros(t["step"].shape + (0,))
  empty = np.all(z == 0.0, axis=-1) & (z.shape[-1] > 0)  # [T, E]
  height = t["green_z"] - scene.CUBE_REST_Z
  moved = np.sqrt((t["green_x"] - t["green_x"][:1]) ** 2 + (t["green_y"] - t["green_y"][:1]) ** 2)
  tcp_to_green = np.sqrt((t["tcp_x"] - t["green_x"]) ** 2 + (t["tcp_y"] - t["green_y"]) ** 2
                         + (t["tcp_z"] - t["green_z"]) ** 2)
  out = {}
  for i, name in enumerate(task_names):
    envs = np.all(t["intention"] == i, axis=0)
    if not envs.any():
      continue
    own = t["reward_" + name][:, envs]
    out[name] = {
        "envs": int(envs.sum()),
        "own_reward_per_step": float(own.mean()),
        "green_height_mean_m": float(height[:, envs].mean()),
        "green_height_max_m": float(height[:, envs].max()),
        "green_above_3cm_fraction": float((height[:, envs] > 0.03).mean()),
        "green_moved_max_m": float(moved[:, envs].max()),   # on the floor, from its step-0 spot
        "envs_green_moved_over_1cm": int((moved[:, envs].max(0) > 0.01).sum()),
        "grasp_fraction": float(t["grasp"][:, envs].mean()),
        "tcp_to_green_mean_m": float(tcp_to_green[:, envs].mean()),
        "reward_per_step_of_every_task": {
            other: float(t["reward_" + other][:, envs].mean()) for other in task_names},
    }
    if z.shape[-1]:  # generated tasks: their embedding
      out[name].update({
          "z_mean": [float(z[:, envs, d].mean()) for d in range(z.shape[-1])],
          "z_last_mean": [float(z[-1, envs, d].mean()) for d in range(z.shape[-1])],
          "empty_mask_fraction": float(empty[:, envs].mean()),
          "empty_mask_fraction_last_100_steps": float(empty[-100:, envs].mean()),
          "envs_mask_empty_at_the_end": int(empty[-1, envs].sum())})
  return out, z, empty, height


def plot(t, task_names, z, empty, height, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  median = lambda x: np.median(x, 1)
  panels = [("z_%d (median)" % d, z[..., d], median) for d in range(z.shape[-1])]
  panels.append(("green cube above rest (m, median)", height, median))
  if empty.any():
    panels.append(("envs whose embedding is all 0 (an empty colour mask)", empty.astype(float),
                   lambda x: x.mean(1)))
  fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4), squeeze=False)
  axes = axes[0]
  steps = np.arange(z.shape[0])
  for i, name in enumerate(task_names):
    envs = np.all(t["intention"] == i, axis=0)
    if not envs.any():
      continue
    for ax, (_, values, reduce) in zip(axes, panels):
      ax.plot(steps, reduce(values[:, envs]), label="%s (%d)" % (name, envs.sum()), lw=1.2)
  for ax, (title, _, _) in zip(axes, panels):
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("step")
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize=7, title="acting intention (envs)", title_fontsize=7)
  fig.tight_layout()
  fig.savefig(path, dpi=110)


def main(argv):
  del argv
  if not os.path.exists(FLAGS.trace):
    raise app.UsageError("no trace at %s" % FLAGS.trace)
  try:
    t = read(FLAGS.trace)
  except ValueError as e:
    raise app.UsageError(str(e))
  task_names = [k[len("reward_"):] for k in t if k.startswith("reward_")]
  out, z, empty, height = summarise(t, task_names)
  if not out:
    raise app.UsageError("no traced env of %s ran one intention for its whole episode (a "
                         "scheduled trace?): trace an --all_tasks evaluation" % FLAGS.trace)
  os.makedirs(os.path.dirname(os.path.abspath(FLAGS.out)), exist_ok=True)
  with open(FLAGS.out + ".json", "w") as f:
    json.dump({"trace": FLAGS.trace, "intentions": out}, f, indent=1)
  plot(t, task_names, z, empty, height, FLAGS.out + ".png")
  for name, s in out.items():
    line = "%-10s own %.3f" % (name, s["own_reward_per_step"])
    if "z_mean" in s:
      line += "  z %s  all 0 %.2f (last 100 steps: %.2f)" % (
          " ".join("%.3f" % v for v in s["z_mean"]), s["empty_mask_fraction"],
          s["empty_mask_fraction_last_100_steps"])
    print(line + "  green up %.3f m (max %.3f, > 3 cm %.2f)  moved max %.3f m (%d envs > 1 cm)"
          "  grasp %.2f  tcp-green %.3f m" % (
              s["green_height_mean_m"], s["green_height_max_m"], s["green_above_3cm_fraction"],
              s["green_moved_max_m"], s["envs_green_moved_over_1cm"], s["grasp_fraction"],
              s["tcp_to_green_mean_m"]))
  print("wrote %s.json and %s.png" % (FLAGS.out, FLAGS.out))


if __name__ == "__main__":
  app.run(main)
