"""plot_run.py on a fake workdir: columns read with gaps dropped, figure written, clear errors."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from tests.experiments._load import EXPERIMENTS, ROOT, load

plot_run = load("plot_run")


def _workdir(tmp_path):
  w = tmp_path / "lift"
  w.mkdir()
  (w / "episodes.csv").write_text("env_steps,wall_clock_s,episodes,success,success_any\n"
                                  "100,1.0,4,0.0,0.25\n200,2.0,4,0.5,0.75\n")
  # chunks.csv has an empty eval column on chunks without evaluation.
  (w / "chunks.csv").write_text("env_steps,wall_clock_s,num_updates,eval/success\n"
                                "100,1.0,8,\n200,2.0,16,0.25\n")
  (w / "experiment.json").write_text(json.dumps({"task": "lift", "inputs": "state"}))
  return str(w)


def test_read_columns_drops_rows_with_gaps(tmp_path):
  w = _workdir(tmp_path)
  cols = plot_run.read_columns(os.path.join(w, "chunks.csv"), ["env_steps", "eval/success"])
  np.testing.assert_array_equal(cols["env_steps"], [200.0])
  np.testing.assert_array_equal(cols["eval/success"], [0.25])
  assert plot_run.read_columns(os.path.join(w, "missing.csv"), ["env_steps"]) == {}
  assert plot_run.run_label(w) == "lift (state inputs)"


def test_pool_rows_merges_rows_of_few_episodes(tmp_path):
  # The session-4 H200 lift run: one env reset out of step, leaving 1-episode rows.
  path = tmp_path / "episodes.csv"
  path.write_text("env_steps,wall_clock_s,episodes,success\n"
                  "10,1,256,0.5\n20,2,1,1.0\n30,3,255,0.0\n40,4,256,0.25\n50,5,1,0.0\n")
  cols = plot_run.read_pooled(str(path), ["env_steps", "wall_clock_s", "success"], "episodes")
  np.testing.assert_array_equal(cols["env_steps"], [10, 30, 50])
  np.testing.assert_array_equal(cols["wall_clock_s"], [1, 3, 5])
  np.testing.assert_array_equal(cols["episodes"], [256, 256, 257])
  np.testing.assert_allclose(cols["success"], [0.5, 1.0 / 256, 0.25 * 256 / 257])
  # Without the count column the rows stay as they are.
  path.write_text("env_steps,success\n10,0.5\n20,1.0\n")
  cols = plot_run.read_pooled(str(path), ["env_steps", "success"], "episodes")
  np.testing.assert_array_equal(cols["success"], [0.5, 1.0])


def test_binary_writes_png_and_pdf(tmp_path):
  w = _workdir(tmp_path)
  out = str(tmp_path / "fig" / "curves")
  res = subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot_run.py"),
                        f"--workdirs={w}", f"--out={out}"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
  assert res.returncode == 0, res.stderr[-2000:]
  for ext in ("png", "pdf"):
    assert os.path.getsize(f"{out}.{ext}") > 1000


def test_workdir_without_curves_is_an_error(tmp_path):
  with pytest.raises(ValueError, match="no episodes.csv"):
    plot_run.plot([str(tmp_path)], ["x"], str(tmp_path / "out"))


def test_binary_on_a_workdir_without_episodes_says_so(tmp_path):
  """A launched workdir (experiment.json, episodes.csv with only its header): a message naming
  it and exit code 1, not a traceback; beside a workdir with curves it is left out."""
  w = tmp_path / "launched"
  w.mkdir()
  (w / "experiment.json").write_text(json.dumps({"task": "lift", "inputs": "state"}))
  (w / "episodes.csv").write_text("env_steps,wall_clock_s,episodes,success,success_any\n")
  out = str(tmp_path / "fig" / "curves")
  run = lambda workdirs: subprocess.run(
      [sys.executable, os.path.join(EXPERIMENTS, "plot_run.py"), "--workdirs=" + workdirs,
       f"--out={out}"], cwd=ROOT, capture_output=True, text=True, timeout=120)
  res = run(str(w))
  assert res.returncode == 1 and "Traceback" not in res.stderr, res.stderr[-2000:]
  assert "nothing to plot: %s has no episodes yet" % w in res.stdout, res.stdout
  assert not os.path.exists(out + ".png")
  (w / "episodes.csv").unlink()
  assert "%s has no episodes yet" % w in run(str(w)).stdout
  res = run("%s,%s" % (_workdir(tmp_path), w))
  assert res.returncode == 0 and "left out: %s has no episodes yet" % w in res.stdout
  assert os.path.exists(out + ".png")
