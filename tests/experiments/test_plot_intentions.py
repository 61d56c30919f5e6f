"""plot_intentions.py on a trace written by runner.write_trace: per-intention figures by
construction, the picture, and clear errors for traces it cannot read."""

import gzip
import json
import os
import subprocess
import sys

import numpy as np

from repmatters.agents import runner
from repmatters.sim import scene
from tests.experiments._load import EXPERIMENTS, ROOT

STEPS = 120
NAMES = ("lift_green", "z0_max", "z0_min")


def _trace(with_z=True):
  """4 envs: two ran lift_green (the first lifts the cube 5 cm from step 30 on), two ran
  z0_min (the second's embedding is all 0 from step 60 on; the first slid 2 cm)."""
  n = 4
  zeros = np.zeros((STEPS, n))
  green_z = zeros + scene.CUBE_REST_Z
  green_z[30:, 0] += 0.05
  green_x = zeros + 0.6
  green_x[10:, 2] += 0.02
  z = np.full((STEPS, n, 2), 0.4)
  z[60:, 3] = 0.0
  rewards = np.zeros((STEPS, n, 3))
  rewards[:, :, 2] = 1.0 - z[..., 0] / 0.8   # z0_min over a range [0, 0.8]
  rewards[:, :2, 0] = 0.25
  trace = {"tcp_z": zeros + 0.2, "green_z": green_z, "grasp": zeros, "finger_ticks": zeros,
           "tcp_x": zeros + 0.6, "tcp_y": zeros, "green_x": green_x, "green_y": zeros,
           "yellow_x": zeros, "yellow_y": zeros, "yellow_z": zeros,
           "action": np.zeros((STEPS, n, 2)),
           "intention": np.broadcast_to([0, 0, 2, 2], (STEPS, n)), "rewards": rewards}
  if with_z:
    trace["z"] = z
  return trace


def _run(*args):
  return subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "plot_intentions.py")]
                        + list(args), cwd=ROOT, capture_output=True, text=True, timeout=120)


def test_per_intention_figures_by_construction(tmp_path):
  path = str(tmp_path / "e_trace.csv")
  runner.write_trace(_trace(), path, NAMES)
  gz = path + ".gz"
  with open(path, "rb") as f, gzip.open(gz, "wb") as g:
    g.write(f.read())
  out = str(tmp_path / "fig" / "intentions")
  res = _run("--trace=" + gz, "--out=" + out)
  assert res.returncode == 0, res.stderr[-2000:]
  assert os.path.getsize(out + ".png") > 0
  got = json.load(open(out + ".json"))["intentions"]
  assert sorted(got) == ["lift_green", "z0_min"]   # z0_max ran in no traced env
  lift, zmin = got["lift_green"], got["z0_min"]
  assert lift["envs"] == 2 and zmin["envs"] == 2
  np.testing.assert_allclose(lift["own_reward_per_step"], 0.25)
  np.testing.assert_allclose(lift["green_above_3cm_fraction"], 0.5 * 90 / STEPS)
  np.testing.assert_allclose(lift["green_height_max_m"], 0.05, atol=1e-4)
  assert lift["envs_green_moved_over_1cm"] == 0 and zmin["envs_green_moved_over_1cm"] == 1
  np.testing.assert_allclose(zmin["green_moved_max_m"], 0.02, atol=1e-4)
  np.testing.assert_allclose(zmin["empty_mask_fraction"], 0.5 * 60 / STEPS)
  np.testing.assert_allclose(zmin["empty_mask_fraction_last_100_steps"], 60 / 200)
  assert zmin["envs_mask_empty_at_the_end"] == 1
  assert lift["empty_mask_fraction"] == 0.0
  # z0_min's reward: 0.5 while z = 0.4, 1 once the embedding is empty.
  np.testing.assert_allclose(zmin["own_reward_per_step"],
                             (0.5 * STEPS + 0.5 * 60 + 60) / (2 * STEPS), rtol=1e-4)
  np.testing.assert_allclose(zmin["z_mean"][0], 0.4 * (1 - 0.5 * 60 / STEPS), rtol=1e-4)
  assert "lift_green" in res.stdout and "wrote" in res.stdout


def test_a_trace_without_an_embedding_has_no_embedding_figures(tmp_path):
  path = str(tmp_path / "e_trace.csv")
  runner.write_trace(_trace(with_z=False), path, NAMES)
  out = str(tmp_path / "intentions")
  res = _run("--trace=" + path, "--out=" + out)
  assert res.returncode == 0, res.stderr[-2000:]
  got = json.load(open(out + ".json"))["intentions"]
  assert "z_mean" not in got["z0_min"] and os.path.exists(out + ".png")


def test_clear_errors(tmp_path):
  res = _run("--trace=" + str(tmp_path / "missing.csv"), "--out=" + str(tmp_path / "x"))
  assert res.returncode != 0 and "no trace at" in res.stderr and "Traceback" not in res.stderr
  old = tmp_path / "old_trace.csv"   # before 2026-12-25: no intention column
  old.write_text("step,env,tcp_z,green_z,action_0\n0,0,0.2,0.03,0.0\n")
  res = _run("--trace=" + str(old), "--out=" + str(tmp_path / "x"))
  assert res.returncode != 0 and "no 'intention' column" in res.stderr
  assert "Traceback" not in res.stderr
  scheduled = _trace()
  scheduled["intention"] = np.where(np.arange(STEPS)[:, None] < 60, 1, 0) + np.zeros((1, 4), int)
  path = str(tmp_path / "scheduled_trace.csv")
  runner.write_trace(scheduled, path, NAMES)
  res = _run("--trace=" + path, "--out=" + str(tmp_path / "x"))
  assert res.returncode != 0 and "one intention for its whole episode" in res.stderr
