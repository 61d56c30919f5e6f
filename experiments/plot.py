"""Learning curves of a sweep in the layout of the paper's figures (PNG + PDF).

  python experiments/plot.py --root=runs/sweeps --sweep=inputs --out=docs/figures/inputs

Reads <root>/<sweep>/<run>/seed_*/episodes.csv; per run draws the median over seeds of
`--metric` (success of the main task at the end of training episodes) against env steps, with
the inter-quartile range shaded. Panels follow the sweep's Layout (e.g. inputs: task columns,
full / medium / small rows; baselines in every panel). Also writes <out>.json with, per run, the
seeds found, the final value and the mean over learning (median and quartiles over seeds).
"""

import csv
import glob
import json
import os
import sys
import textwrap
from typing import Dict, List, Optional, Sequence, Tuple

import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  pylint: disable=wrong-import-position
import numpy as np  # noqa: E402  pylint: disable=wrong-import-position
from absl import app, flags  # noqa: E402  pylint: disable=wrong-import-position

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
  sys.path.insert(0, HERE)
import sweeps  # noqa: E402  pylint: disable=wrong-import-position

FLAGS = flags.FLAGS


def read_columns(path: str, names: List[str]) -> Dict[str, np.ndarray]:
  """Columns of a CSV as float arrays, rows with an empty value in any of `names` dropped;
  {} for a missing file or no complete row."""
  if not os.path.exists(path):
    return {}
  with open(path) as f:
    rows = [r for r in csv.DictReader(f) if all(r.get(n) not in (None, "") for n in names)]
  return {n: np.array([float(r[n]) for r in rows]) for n in names} if rows else {}


def pool_rows(cols: Dict[str, np.ndarray], weight: str,
              keep: Sequence[str] = ("env_steps", "wall_clock_s")) -> Dict[str, np.ndarray]:
  """Merges rows that count few episodes into the rows after them.

  A row of episodes.csv averages the episodes that ended in one chunk; an env that once reset
  out of step with the others leaves rows of 1 episode (a success of 0 or 1) between rows of
  255. Rows are pooled until they hold at least half the median row's episodes: `weight`
  (the episode count) adds up, the other columns but `keep` (taken from the pool's last row)
  are averaged with those weights; a short pool at the end joins the one before it.
  """
  w = cols[weight]
  if not len(w):
    return cols
  need = 0.5 * float(np.median(w))
  avg = [k for k in cols if k != weight and k not in keep]
  groups, start = [], 0
  for i in range(len(w)):
    if w[start:i + 1].sum() >= need:
      groups.append((start, i + 1))
      start = i + 1
  if start < len(w):
    if groups:
      groups[-1] = (groups[-1][0], len(w))
    else:
      groups.append((start, len(w)))
  out = {k: [] for k in cols}
  for a, b in groups:
    ww = w[a:b]
    total = ww.sum()
    out[weight].append(total)
    for k in keep:
      if k in cols:
        out[k].append(cols[k][b - 1])
    for k in avg:
      out[k].append(float(np.sum(ww * cols[k][a:b]) / total) if total > 0 else float("nan"))
  return {k: np.asarray(v, np.float64) for k, v in out.items()}


def count_column(metric: str) -> str:
  """The episodes.csv column counting the episodes behind `metric` (pinned_* have their own)."""
  return "pinned_episodes" if metric.startswith("pinned_") else "episodes"


def read_pooled(path: str, names: List[str], weight: str) -> Dict[str, np.ndarray]:
  """read_columns, then pool_rows by the episode-count column `weight` (when the CSV has it)."""
  header = []
  if os.path.exists(path):
    with open(path) as f:
      header = next(csv.reader(f), [])
  if weight not in header:
    return read_columns(path, names)
  cols = read_columns(path, list(names) + [weight])
  return pool_rows(cols, weight) if cols else cols


def read_curve(path: str, metric: str) -> Optional[Tuple[np.ndarray, np.ndarray]]:
  """(env_steps, metric) of one episodes.csv, sorted by env steps, rows of few episodes pooled
  (pool_rows); None if empty."""
  cols = read_pooled(path, ["env_steps", metric], count_column(metric))
  if not cols:
    return None
  order = np.argsort(cols["env_steps"], kind="stable")
  return cols["env_steps"][order], cols[metric][order]


def seed_stats(curves: List[Tuple[np.ndarray, np.ndarray]], points: int) -> Dict[str, np.ndarray]:
  """Median and quartiles over seeds on a common grid (the env steps all seeds reached)."""
  if points < 2:
    raise ValueError("points must be >= 2, got %d" % points)
  lo = max(c[0][0] for c in curves)
  hi = min(c[0][-1] for c in curves)
  grid = np.linspace(lo, hi, points) if hi > lo else np.array([hi])
  ys = np.stack([np.interp(grid, x, y) for x, y in curves])
  q25, median, q75 = np.percentile(ys, [25, 50, 75], axis=0)
  means = ys.mean(axis=1)
  return {"x": grid, "median": median, "q25": q25, "q75": q75, "per_seed_mean": means,
          "per_seed_final": ys[:, -1]}


def load_sweep(root: str, sweep: sweeps.Sweep, runs, metric: str, points: int):
  """run name -> (run, seeds, stats) for the runs with at least one non-empty episodes.csv."""
  out = {}
  for run in runs:
    curves, seeds = [], []
    pattern = os.path.join(root, sweep.name, run.name, "seed_*", "episodes.csv")
    for path in sorted(glob.glob(pattern)):
      curve = read_curve(path, metric)
      if curve is not None:
        curves.append(curve)
        seeds.append(os.path.basename(os.path.dirname(path)))
    if curves:
      out[run.name] = (run, seeds, seed_stats(curves, points))
  return out


def why_nothing(root: str, sweep: sweeps.Sweep, runs, metric: str) -> str:
  """Why load_sweep found no curve: no episodes.csv, none with `metric`, or no rows yet."""
  where = os.path.join(root, sweep.name)
  paths = sorted(p for run in runs for p in glob.glob(
      os.path.join(where, run.name, "seed_*", "episodes.csv")))
  if not paths:
    return "no episodes.csv under %s for these runs" % where
  headers = []
  for path in paths:
    with open(path) as f:
      headers.append(next(csv.reader(f), []))
  with_metric = [p for p, h in zip(paths, headers) if metric in h]
  if not with_metric:
    return ("no episodes.csv under %s has a %r column (%d found; see --metric)"
            % (where, metric, len(paths)))
  return ("the episodes.csv files under %s have no episodes yet (%d found, e.g. %s: no rows "
          "with %r; train_agent adds them as episodes end)" % (where, len(with_metric),
                                                             with_metric[0], metric))


def _values(runs, key: Optional[str], given) -> List[Optional[str]]:
  """The panel values of a layout axis: the given order, kept to values some run has (a slice
  draws only its panels; baselines, tagged None, join every panel but make none)."""
  if key is None:
    return [None]
  present = {r.tag.get(key) for r in runs} - {None}
  if given:
    kept = [v for v in given if v in present]
    return kept or [None]
  return sorted(present) or [None]


def _in_panel(run, key, value) -> bool:
  return key is None or run.tag.get(key) in (value, None)


def plot(data, sweep: sweeps.Sweep, out: str, metric: str) -> List[str]:
  """Draws the figure; returns the written paths."""
  layout = sweep.layout
  runs = [d[0] for d in data.values()]
  cols = _values(runs, layout.cols, layout.col_values)
  rows = _values(runs, layout.rows, layout.row_values)
  lines = sorted({r.tag.get(layout.line) for r in runs}, key=str)
  colours = {v: plt.get_cmap("tab10")(i % 10) for i, v in enumerate(lines)}
  ncols = len(cols) + (1 if layout.aggregate else 0)
  fig, axes = plt.subplots(len(rows), ncols, figsize=(3.6 * ncols, 2.8 * len(rows)),
                           squeeze=False, sharey=True)
  for i, row in enumerate(rows):
    for j, col in enumerate(cols):
      ax = axes[i][j]
      for run, seeds, stats in data.values():
        if not (_in_panel(run, layout.rows, row) and _in_panel(run, layout.cols, col)):
          continue
        label = run.tag.get(layout.line)
        c = colours[label]
        ax.plot(stats["x"], stats["median"], color=c, label="%s (%d)" % (label, len(seeds)))
        ax.fill_between(stats["x"], stats["q25"], stats["q75"], color=c, alpha=0.2, lw=0)
      title = " / ".join(str(v) for v in (col, row) if v is not None)
      ax.set_title(title, fontsize=9)
      ax.grid(alpha=0.3)
      if metric.startswith("success"):   # rates: the whole [0, 1] range, even when all are 0
        ax.set_ylim(-0.02, 1.02)
      if i == len(rows) - 1:
        ax.set_xlabel("env steps")
      if j == 0:
        ax.set_ylabel(metric)
      if ax.lines:
        ax.legend(fontsize=6, loc="upper left")
    if layout.aggregate:
      _aggregate(axes[i][-1], data, layout, cols, lines, colours, metric)
  # Wrapped to the figure's width (about 13 characters an inch at 10 pt): a one-panel slice's
  # title ran off both edges.
  title = "%s (median, IQR over seeds; legend: seeds)" % (layout.title or sweep.name)
  fig.suptitle(textwrap.fill(title, width=max(30, int(13 * 3.6 * ncols))), fontsize=10)
  return save_figure(fig, out, dpi=130)


def save_figure(fig, out: str, dpi: int = 130) -> List[str]:
  """Writes <out>.png and <out>.pdf (making the folder), closes the figure, returns the paths."""
  fig.tight_layout()
  os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
  paths = [out + ".png", out + ".pdf"]
  for path in paths:
    fig.savefig(path, dpi=dpi)
  plt.close(fig)
  return paths


def _aggregate(ax, data, layout, cols, lines, colours, metric) -> None:
  """Grouped bars: mean of the metric over learning, median and IQR over seeds."""
  width = 0.8 / max(len(lines), 1)
  for k, line in enumerate(lines):
    for j, col in enumerate(cols):
      for run, _, stats in data.values():
        if run.tag.get(layout.line) == line and _in_panel(run, layout.cols, col):
          q25, med, q75 = np.percentile(stats["per_seed_mean"], [25, 50, 75])
          ax.bar(j + k * width, med, width, color=colours[line],
                 yerr=[[med - q25], [q75 - med]], label=line if j == 0 else None)
  ax.set_xticks([j + 0.4 - width / 2 for j in range(len(cols))])
  ax.set_xticklabels([str(c) for c in cols])
  ax.set_xlabel(layout.cols)
  ax.set_title("mean %s over learning" % metric, fontsize=9)
  ax.legend(fontsize=6)


def summary(data) -> Dict[str, Dict]:
  out = {}
  for name, (_, seeds, stats) in data.items():
    q = lambda v: dict(zip(("q25", "median", "q75"), np.percentile(v, [25, 50, 75]).tolist()))
    out[name] = {"seeds": seeds, "env_steps_common": float(stats["x"][-1]),
                 "final": q(stats["per_seed_final"]), "mean_over_learning": q(stats["per_seed_mean"])}
  return out


def main(argv):
  del argv
  if not FLAGS.sweep:
    raise app.UsageError("--sweep is required")
  try:
    sweep, runs = sweeps.resolve(FLAGS.sweep, FLAGS.extra_representations)
  except ValueError as e:
    raise app.UsageError(str(e)) from e
  if FLAGS.points < 2:
    raise app.UsageError("--points must be >= 2 (grid points of the resampled curves), got %d"
                         % FLAGS.points)
  out = FLAGS.out or os.path.join("docs", "figures", sweep.name)
  data = load_sweep(FLAGS.root, sweep, runs, FLAGS.metric, FLAGS.points)
  if not data:
    print("nothing to plot for sweep %s: %s" % (FLAGS.sweep,
                                                why_nothing(FLAGS.root, sweep, runs, FLAGS.metric)))
    return 1
  paths = plot(data, sweep, out, FLAGS.metric)
  with open(out + ".json", "w") as f:
    json.dump(summary(data), f, indent=1, sort_keys=True)
  print("plotted %d runs: %s" % (len(data), ", ".join(paths + [out + ".json"])))
  return 0


def define_flags() -> None:
  """The binary's flags (defined only when run, so tests can import this module)."""
  flags.DEFINE_string("root", "runs/sweeps", "root of the sweeps' workdirs")
  flags.DEFINE_string("sweep", None, "sweep name (a slice keeps only its runs): inputs, inputs:lift")
  flags.DEFINE_string("out", None, "output path without extension (default docs/figures/<sweep>)")
  flags.DEFINE_string("metric", "success", "episodes.csv column: success | success_any | return_*")
  flags.DEFINE_integer("points", 200, "grid points of the resampled curves")
  flags.DEFINE_list("extra_representations", [], "representations of your own that run_sweep.py "
                    "--extra_representations added to the studies")


if __name__ == "__main__":
  define_flags()
  app.run(main)
