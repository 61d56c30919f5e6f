"""plot_representation.py on fake evals.csv files: panels with data only, clear errors."""

import os
import subprocess
import sys

import pytest

from tests.experiments._load import EXPERIMENTS, ROOT, load

plot_representation = load("plot_representation")


def _workdir(tmp_path, name, text):
  w = tmp_path / name
  w.mkdir()
  (w / "evals.csv").write_text(text)
  return str(w)


def test_panels_and_binary(tmp_path):
  monet = _workdir(tmp_path, "rep_monet", "step,train_wall_s,eval_s,fg_ari,mig_full,"
                   "mig_full_independent\n100,60,2,0.5,0.1,0.2\n200,120,2,0.9,,0.3\n")
  vae = _workdir(tmp_path, "rep_vae", "step,train_wall_s,eval_s,reconstruction_mse\n10,30,1,0.01\n")
  out = str(tmp_path / "fig" / "bars")
  paths = plot_representation.plot([monet, vae], ["monet", "vae"], out)
  assert paths == [out + ".png", out + ".pdf"] and all(os.path.getsize(p) > 0 for p in paths)
  assert plot_representation.workdir_label(monet) == "monet"
  res = subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot_representation.py"),
                        f"--workdirs={monet},{vae}", f"--out={out}2"], cwd=ROOT,
                       capture_output=True, text=True, timeout=120)
  assert res.returncode == 0, res.stderr[-2000:]
  assert os.path.exists(out + "2.png")


def test_no_metric_is_a_clear_error(tmp_path):
  empty = _workdir(tmp_path, "rep_x", "step,train_wall_s,eval_s\n1,2,3\n")
  with pytest.raises(ValueError, match="eval_every_s"):
    plot_representation.plot([empty], ["x"], str(tmp_path / "f"))
  res = subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot_representation.py"),
                        f"--workdirs={tmp_path / 'missing'}"], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
  assert res.returncode != 0 and "not a directory" in res.stderr
