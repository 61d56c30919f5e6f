"""What each intention of a generated-task run does: an `evaluate.py --all_tasks --trace_envs=N`
trace of the Sawyer cell read per acting intention.

  python docs/measurements/cpu_s53/aux_intentions.py TRACE.csv[.gz] OUT.json OUT.png

Per intention (the traced envs that ran its policy for the whole episode): its own task's mean
reward per step, each embedding dimension's mean and the fraction of steps at exactly 0 (an empty
colour mask gives z = 0 in every dimension, the literal formula's value), the green cube's height
above its resting height (mean, and the fraction of steps above 3 cm, where `lift_green` starts
to pay), how far it moved on the floor from where it started, how often the gripper holds it,
and the TCP's distance to it. The PNG draws, per
intention, the median over its envs of each embedding dimension, of the green cube's height and
the fraction of its envs whose green mask is empty, against the step.
"""

import csv
import gzip
import json
import sys

import numpy as np

from repmatters.sim import scene


def read(path):
  with (gzip.open(path, "rt") if path.endswith(".gz") else open(path)) as f:
    rows = list(csv.DictReader(f))
  cols = {k: np.array([float(r[k]) for r in rows]) for k in rows[0]}
  steps, envs = int(cols["step"].max()) + 1, int(cols["env"].max()) + 1
  return {k: v.reshape(steps, envs) for k, v in cols.items()}  # [T, E]


def summarise(t, task_names):
  z_keys = sorted((k for k in t if k.startswith("z_")), key=lambda k: int(k[2:]))
  z = np.stack([t[k] for k in z_keys], -1)  # [T, E, D]
  empty = np.all(z == 0.0, axis=-1)  # [T, E]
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
        "z_mean": [float(z[:, envs, d].mean()) for d in range(z.shape[-1])],
        "z_last_mean": [float(z[-1, envs, d].mean()) for d in range(z.shape[-1])],
        "empty_mask_fraction": float(empty[:, envs].mean()),
        "empty_mask_fraction_last_100_steps": float(empty[-100:, envs].mean()),
        "green_height_mean_m": float(height[:, envs].mean()),
        "green_height_max_m": float(height[:, envs].max()),
        "green_above_3cm_fraction": float((height[:, envs] > 0.03).mean()),
        "green_moved_max_m": float(moved[:, envs].max()),   # on the floor, from its step-0 spot
        "envs_green_moved_over_1cm": int((moved[:, envs].max(0) > 0.01).sum()),
        "envs_mask_empty_at_the_end": int(empty[-1, envs].sum()),
        "grasp_fraction": float(t["grasp"][:, envs].mean()),
        "tcp_to_green_mean_m": float(tcp_to_green[:, envs].mean()),
        "reward_per_step_of_every_task": {
            other: float(t["reward_" + other][:, envs].mean()) for other in task_names},
    }
  return out, z, empty, height


def plot(t, task_names, z, empty, height, path):
  import matplotlib  # pylint: disable=g-import-not-at-top
  matplotlib.use("Agg")
  import matplotlib.pyplot as plt  # pylint: disable=g-import-not-at-top
  panels = [("z_%d (median)" % d, z[..., d]) for d in range(z.shape[-1])]
  panels += [("green cube above rest (m, median)", height),
             ("envs with an empty green mask", empty.astype(float))]
  fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.4))
  steps = np.arange(z.shape[0])
  for i, name in enumerate(task_names):
    envs = np.all(t["intention"] == i, axis=0)
    if not envs.any():
      continue
    for ax, (title, values) in zip(axes, panels):
      line = values[:, envs].mean(1) if title.startswith("envs") else np.median(values[:, envs], 1)
      ax.plot(steps, line, label="%s (%d)" % (name, envs.sum()), lw=1.2)
  for ax, (title, _) in zip(axes, panels):
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("step")
    ax.grid(alpha=0.3)
  axes[0].legend(fontsize=7, title="acting intention (envs)", title_fontsize=7)
  fig.tight_layout()
  fig.savefig(path, dpi=110)


def main(trace_path, out_json, out_png):
  t = read(trace_path)
  task_names = [k[len("reward_"):] for k in t if k.startswith("reward_")]
  out, z, empty, height = summarise(t, task_names)
  with open(out_json, "w") as f:
    json.dump({"trace": trace_path, "intentions": out}, f, indent=1)
  plot(t, task_names, z, empty, height, out_png)
  for name, s in out.items():
    print("%-10s own %.3f  z %s  empty %.2f (last 100: %.2f)  green up %.3f m (max %.3f, "
          ">3 cm %.2f)  moved max %.3f m (%d envs > 1 cm)  grasp %.2f  tcp-green %.3f m"
          % (name, s["own_reward_per_step"], ["%.3f" % v for v in s["z_mean"]],
             s["empty_mask_fraction"], s["empty_mask_fraction_last_100_steps"],
             s["green_height_mean_m"], s["green_height_max_m"], s["green_above_3cm_fraction"],
             s["green_moved_max_m"], s["envs_green_moved_over_1cm"], s["grasp_fraction"],
             s["tcp_to_green_mean_m"]))


if __name__ == "__main__":
  main(*sys.argv[1:4])
