"""The train binary runs a few steps, checkpoints and resumes; the evaluator reads it."""

import csv
import json
import os
import subprocess
import sys

from tests import signal_helpers

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))


def run(script, *args):
  cmd = [sys.executable, os.path.join(REPO, "experiments", script), *args]
  out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=REPO))
  assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
  return out.stdout


def test_train_resume_and_evaluate(tmp_path):
  workdir = str(tmp_path / "vae")
  common = ["--model=beta_vae_disentangled", "--size=small", f"--workdir={workdir}",
            "--image_size=32", "--batch_size=4", "--log_every=2", "--figure_every=3",
            "--checkpoint_every=3", "--selection_samples=64"]
  out = run("train_representation.py", "--steps=4", *common)
  assert "step 4" in out and "no --dataset_dir: training on synthetic moving squares" in out
  ckpts = os.path.join(workdir, "checkpoints")
  assert sorted(int(s) for s in os.listdir(ckpts) if s.isdigit()) == [3, 4]
  assert os.path.exists(os.path.join(workdir, "figures", "step_00000003.png"))
  assert any(f.startswith("events") for f in os.listdir(os.path.join(workdir, "tb")))
  with open(os.path.join(workdir, "selection.json")) as f:
    sel = json.load(f)
  assert len(sel["selection"]["small"]) == 2 and len(sel["selection"]["medium"]) == 16

  out = run("train_representation.py", "--steps=6", "--eval_every_s=1e-3", "--eval_frames=8",
            *common)
  assert "resumed from step 4" in out and "step 6" in out
  with open(os.path.join(workdir, "evals.csv")) as f:  # a held-out evaluation per step here
    rows = list(csv.DictReader(f))
  assert [int(r["step"]) for r in rows] == [5, 6]
  assert all(0.0 <= float(r["mig_full"]) <= 1.0 and float(r["reconstruction_mse"]) > 0
             and float(r["train_wall_s"]) > 0 for r in rows)
  with open(os.path.join(workdir, "selection.json")) as f:
    sel = json.load(f)  # re-chosen for the resumed model

  result_path = str(tmp_path / "eval.json")
  out = run("evaluate_representation.py", f"--workdir={workdir}", "--size=small",
            "--num_frames=64", "--batch_size=32", f"--output={result_path}")
  with open(result_path) as f:
    result = json.load(f)
  assert result["size"] == "small" and result["frames"] == 64
  assert result["selection"] == sel["selection"]["small"]
  for key in ("reconstruction_mse", "mig_full", "dci_disentanglement_full", "mig_selected"):
    assert key in result and key in out


def test_untrained_model_checkpoint(tmp_path):
  workdir = str(tmp_path / "colour")
  out = run("train_representation.py", "--model=colour_segmentation", "--size=small",
            f"--workdir={workdir}", "--image_size=32", "--steps=5")
  assert "step 0" in out
  out = run("evaluate_representation.py", f"--workdir={workdir}", "--num_frames=256")
  assert "colour_segmentation" in out
  with open(os.path.join(workdir, "eval_small.json")) as f:
    result = json.load(f)
  # colour means are exact square positions: almost all information about the factors.
  assert result["dci_informativeness_full"] > 0.8


def test_time_budget_stops_checkpoints_and_logs(tmp_path):
  """--stop_after_s=0.001 stops after the first step with a checkpoint and a log row; a rerun resumes."""
  workdir = str(tmp_path / "tp")
  common = ["--model=transporter", f"--workdir={workdir}", "--image_size=32", "--batch_size=2",
            "--log_every=1", "--figure_every=1000", "--checkpoint_every=1000",
            "--selection_samples=32", "--steps=1000"]
  out = run("train_representation.py", "--stop_after_s=0.001", *common)
  assert "time budget reached" in out and "step 1 " in out
  with open(os.path.join(workdir, "log.csv")) as f:
    rows = [line.strip().split(",") for line in f]
  assert rows[0][:3] == ["step", "wall_s", "images_per_s"] and "loss" in rows[0]
  assert rows[1][0] == "1" and float(rows[1][2]) > 0
  out = run("train_representation.py", "--stop_after_s=0.001", *common)
  assert "resumed from step 1" in out and "step 2 " in out
  with open(os.path.join(workdir, "log.csv")) as f:
    rows = [line.strip().split(",") for line in f]
  assert [r[0] for r in rows[1:]] == ["1", "2"]
  assert float(rows[2][1]) >= float(rows[1][1])  # wall-clock carries over the resume


def test_steps_per_call_reaches_the_exact_step_count(tmp_path):
  """5 steps at 2 per call: two scanned calls and one single step, checkpoints at 2 and 4."""
  workdir = str(tmp_path / "vae")
  out = run("train_representation.py", "--model=beta_vae_entangled", "--size=small",
            f"--workdir={workdir}", "--image_size=16", "--batch_size=2", "--steps=5",
            "--steps_per_call=2", "--log_every=2", "--figure_every=1000", "--checkpoint_every=2")
  assert "step 5," in out
  ckpts = os.path.join(workdir, "checkpoints")
  assert sorted(int(s) for s in os.listdir(ckpts) if s.isdigit())[-1] == 5
  with open(os.path.join(workdir, "log.csv")) as f:
    assert [line.split(",")[0] for line in f][1:] == ["2", "4", "5"]


def test_sigterm_saves_and_exits_143(tmp_path):
  """SIGTERM once the log has a row: the step under way finishes, a checkpoint is saved, and
  the binary exits 143 (128 + SIGTERM); a rerun resumes from it."""
  workdir = tmp_path / "tp"
  common = ["--model=transporter", f"--workdir={workdir}", "--image_size=32", "--batch_size=2",
            "--log_every=1", "--figure_every=1000", "--checkpoint_every=1000",
            "--selection_samples=32", "--steps=1000000"]
  cmd = [sys.executable, os.path.join(REPO, "experiments", "train_representation.py"), *common]
  proc = subprocess.Popen(cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                          text=True, env=dict(os.environ, PYTHONPATH=REPO))
  stdout, stderr = signal_helpers.signal_after_rows(proc, workdir / "log.csv")
  assert proc.returncode == 143, stdout[-2000:] + stderr[-2000:]
  assert "SIGTERM after" in stdout and "rerun on" in stdout
  saved = [int(s) for s in os.listdir(workdir / "checkpoints") if s.isdigit()]
  assert len(saved) == 1 and saved[0] >= 1
  out = run("train_representation.py", "--stop_after_s=0.001", *common)
  assert "resumed from step %d" % saved[0] in out
