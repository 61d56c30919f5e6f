"""Quality-bar curves of train_representation workdirs (their evals.csv), PNG + PDF.

  python experiments/plot_representation.py --workdirs=runs/rep_monet,runs/rep_transporter \
      --out=docs/figures/representation_bars

One panel per metric that some workdir logged (train_representation.py --eval_every_s):
MONet foreground ARI, the Transporter's worst-cube fraction of frames with a keypoint within
2 px, MIG over the identifiable factors, reconstruction MSE; against training wall-clock
(evaluation excluded), with issue 5's bar drawn where there is one.
"""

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
from plot import read_columns, save_figure  # noqa: E402  pylint: disable=wrong-import-position

FLAGS = flags.FLAGS
# (evals.csv column, panel title, bar or None)
METRICS = (("fg_ari", "MONet foreground ARI", 0.85),
           ("keypoints/min_within", "keypoint within 2 px, worst cube (fraction of frames)", 0.9),
           ("mig_full", "MIG (identifiable factors, trajectory frames)", None),
           ("mig_full_independent", "MIG (identifiable factors, scenes with independent factors)",
            None),
           ("reconstruction_mse", "reconstruction MSE", None))


def workdir_label(workdir: str) -> str:
  """The workdir's folder name without the device suite's 'rep_' prefix."""
  name = os.path.basename(os.path.normpath(workdir))
  return name[4:] if name.startswith("rep_") and len(name) > 4 else name


def plot(workdirs: List[str], labels: List[str], out: str) -> List[str]:
  """Draws the panels that have data; returns the written paths. Raises if there is none."""
  curves = []  # (metric index, label, x minutes, y)
  for workdir, label in zip(workdirs, labels):
    path = os.path.join(workdir, "evals.csv")
    for i, (column, _, _) in enumerate(METRICS):
      cols = read_columns(path, ["train_wall_s", column])
      if cols:
        curves.append((i, label, cols["train_wall_s"] / 60.0, cols[column]))
  if not curves:
    raise ValueError("no evals.csv with a quality metric in %s (train with --eval_every_s)"
                     % workdirs)
  panels = sorted({c[0] for c in curves})
  fig, axes = plt.subplots(len(panels), 1, figsize=(7, 2.6 * len(panels)), squeeze=False)
  for ax, i in zip(axes[:, 0], panels):
    _, title, bar = METRICS[i]
    for _, label, x, y in (c for c in curves if c[0] == i):
      ax.plot(x, y, "o-", ms=3, label=label)
    if bar is not None:
      ax.axhline(bar, color="k", ls="--", lw=0.8, label="bar %.2f" % bar)
    ax.set_title(title, fontsize=9)
    ax.set_xlabel("training wall-clock (minutes, evaluation excluded)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7)
  return save_figure(fig, out, dpi=120)


def main(argv):
  del argv
  workdirs = list(FLAGS.workdirs)
  for w in workdirs:
    if not os.path.isdir(w):
      raise app.UsageError("%s is not a directory" % w)
  labels = list(FLAGS.labels) or [workdir_label(w) for w in workdirs]
  if len(labels) != len(workdirs):
    raise app.UsageError("--labels needs one label per workdir")
  try:
    paths = plot(workdirs, labels, FLAGS.out)
  except ValueError as e:
    raise app.UsageError(str(e)) from e
  for p in paths:
    print("wrote", p)


if __name__ == "__main__":
  flags.DEFINE_list("workdirs", None, "train_representation workdirs (comma-separated)",
                    required=True)
  flags.DEFINE_list("labels", [], "one label per workdir (default: the folder name)")
  flags.DEFINE_string("out", "docs/figures/representation_bars", "output path without extension")
  app.run(main)
