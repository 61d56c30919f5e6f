"""train_representation.py: degenerate loop flags are refused up front (--log_every < 1, negative
periods) or mean off (--figure_every=0, --checkpoint_every=0, --checkpoint_every_s=0); --camera
without --dataset_dir is an error (the synthetic squares have no cameras)."""

import json
import os
import subprocess
import sys

import pytest

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY = ["--model=beta_vae_entangled", "--image_size=16", "--batch_size=2",
        "--config=" + json.dumps({"filters": [4, 4, 4, 4], "hidden": 8})]


def _run(*args):
  cmd = [sys.executable, os.path.join(REPO, "experiments", "train_representation.py"), *args]
  return subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300,
                        env=dict(os.environ, PYTHONPATH=REPO))


@pytest.mark.parametrize("flag, message", [
    ("--log_every=0", "--log_every must be >= 1"),
    ("--figure_every=-1", "--figure_every must be >= 0 (0: off), got -1"),
    ("--checkpoint_every=-5", "--checkpoint_every must be >= 0 (0: off), got -5"),
    ("--checkpoint_every_s=-1", "--checkpoint_every_s must be >= 0"),
    ("--steps_per_call=0", "--steps_per_call must be >= 1"),
    ("--batch_size=-2", "--batch_size must be >= 0"),
    ("--camera=front_right", "--camera=front_right needs --dataset_dir"),
])
def test_bad_flags_are_refused_before_anything_is_built(tmp_path, flag, message):
  workdir = tmp_path / "rep"
  out = _run(*TINY, f"--workdir={workdir}", "--steps=2", flag)
  assert out.returncode != 0
  assert message in out.stderr, out.stderr[-3000:]
  assert "Traceback" not in out.stderr   # a usage error, not a crash
  assert not workdir.exists()


def test_zero_periods_mean_off(tmp_path):
  workdir = tmp_path / "rep"
  out = _run(*TINY, f"--workdir={workdir}", "--steps=3", "--log_every=1", "--figure_every=0",
             "--checkpoint_every=0", "--checkpoint_every_s=0")
  assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
  assert "step 3" in out.stdout
  ckpts = os.listdir(workdir / "checkpoints")
  assert sorted(int(s) for s in ckpts if s.isdigit()) == [3]         # only the final one
  assert os.listdir(workdir / "figures") == ["step_00000003.png"]   # only the final one
