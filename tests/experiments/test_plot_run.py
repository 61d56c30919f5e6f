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
