"""plot.py on fake episodes.csv files: statistics over seeds and the written figure."""

import csv
import os
import subprocess
import sys

import numpy as np

from tests.experiments._load import EXPERIMENTS, ROOT, load

plot = load("plot")


def _write(path, steps, success):
  os.makedirs(os.path.dirname(path), exist_ok=True)
  with open(path, "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["env_steps", "wall_clock_s", "episodes", "success", "success_any", "return_reach"])
    for s, y in zip(steps, success):
      w.writerow([s, 1.0, 4, y, y, 0.5])


def test_seed_stats_median_and_common_range():
  curves = [(np.array([0.0, 100.0]), np.array([0.0, 1.0])),
            (np.array([0.0, 50.0]), np.array([0.0, 0.0]))]
  stats = plot.seed_stats(curves, points=3)
  np.testing.assert_allclose(stats["x"], [0, 25, 50])  # up to the steps all seeds reached
  np.testing.assert_allclose(stats["median"], [0, 0.125, 0.25])
  np.testing.assert_allclose(stats["q75"], [0, 0.1875, 0.375])


def test_plot_writes_png_and_pdf(tmp_path):
  root = str(tmp_path / "sweeps")
  base = os.path.join(root, "toy")
  _write(os.path.join(base, "point_mass-uniform", "seed_0", "episodes.csv"), [256, 512], [0, 1])
  _write(os.path.join(base, "point_mass-sacq_improved", "seed_0", "episodes.csv"),
         [256, 512, 768], [0.5, 0.5, 1])
  sweep, runs = plot.sweeps.resolve("toy")
  data = plot.load_sweep(root, sweep, runs, "success", 10)
  assert set(data) == {"point_mass-uniform", "point_mass-sacq_improved"}
  out = str(tmp_path / "fig" / "toy")
  paths = plot.plot(data, sweep, out, "success")
  for path in paths:
    assert os.path.getsize(path) > 1000, path
  summ = plot.summary(data)
  assert summ["point_mass-uniform"]["final"]["median"] == 1.0
  assert summ["point_mass-sacq_improved"]["mean_over_learning"]["median"] > 0.5


def test_nothing_to_plot_message(tmp_path):
  proc = subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot.py"), "--sweep=inputs",
                         "--root=" + str(tmp_path), "--out=" + str(tmp_path / "x")],
                        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)
  assert proc.returncode == 1
  assert "nothing to plot" in proc.stdout
  assert not os.path.exists(str(tmp_path / "x.png"))


def test_a_slice_draws_only_its_panels():
  sweep, runs = plot.sweeps.resolve("aux_tasks")
  layout = sweep.layout
  lift_small = [r for r in runs if r.tag["task"] == "lift" and r.tag["size"] in ("small", None)]
  # Rows: only lift has runs; columns: the baselines (size None) make no 'medium' panel.
  assert plot._values(lift_small, layout.rows, layout.row_values) == ["lift"]
  assert plot._values(lift_small, layout.cols, layout.col_values) == ["small"]
  assert plot._values(runs, layout.cols, layout.col_values) == ["medium", "small"]
  baselines = [r for r in runs if r.tag["size"] is None]
  assert plot._values(baselines, layout.cols, layout.col_values) == [None]


def _plot_binary(*args):
  return subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot.py")] + list(args),
                        cwd=ROOT, capture_output=True, text=True, timeout=120, check=False)


def test_too_few_points_is_a_usage_error(tmp_path):
  root = str(tmp_path / "sweeps")
  _write(os.path.join(root, "toy", "point_mass-uniform", "seed_0", "episodes.csv"),
         [256, 512], [0, 1])
  for points in ("0", "1", "-1"):
    proc = _plot_binary("--sweep=toy", "--root=" + root, "--out=" + str(tmp_path / "x"),
                        "--points=" + points)
    assert proc.returncode == 1 and "--points must be >= 2" in proc.stderr, proc.stderr[-500:]
    assert "Traceback" not in proc.stderr


def test_episodes_csv_with_only_its_header_has_no_episodes_yet(tmp_path):
  root = str(tmp_path / "sweeps")
  _write(os.path.join(root, "toy", "point_mass-uniform", "seed_0", "episodes.csv"), [], [])
  proc = _plot_binary("--sweep=toy", "--root=" + root, "--out=" + str(tmp_path / "x"))
  assert proc.returncode == 1
  assert "nothing to plot" in proc.stdout and "no episodes yet" in proc.stdout, proc.stdout
  assert "seed_0" in proc.stdout
  # A metric no file has is named as such.
  proc = _plot_binary("--sweep=toy", "--root=" + root, "--out=" + str(tmp_path / "x"),
                      "--metric=return_nosuch")
  assert proc.returncode == 1 and "has a 'return_nosuch' column" in proc.stdout, proc.stdout
