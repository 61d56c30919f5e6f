"""experiments/benchmark_learner.py on CPU: the learner update alone, timed per K and samples."""

import json
import os
import subprocess
import sys

from tests.agents.test_end_to_end import ROOT

TINY = ["--task=point_mass", "--updates_per_call=2", "--calls=1", "--override=batch_size=4",
        "--override=policy_torso_size=8", "--override=critic_torso_size=8",
        "--override=policy_head_size=8", "--override=critic_head_size=8"]


def _run(args):
  return subprocess.run([sys.executable, "experiments/benchmark_learner.py"] + args, cwd=ROOT,
                        env=dict(os.environ, JAX_PLATFORMS="cpu"), capture_output=True,
                        text=True, timeout=300)


def test_benchmark_learner_times_each_head_count_and_sample_count(tmp_path):
  out_json = str(tmp_path / "new" / "bench.jsonl")  # a folder made up front
  proc = _run(TINY + ["--num_tasks=0,5", "--num_samples=3,1", "--json_out=" + out_json])
  assert proc.returncode == 0, proc.stderr[-3000:]
  with open(out_json) as f:
    rows = [json.loads(line) for line in f]
  # K = 0 is the task's own head count (point_mass: near, right and reach).
  assert [(r["num_tasks"], r["num_samples"]) for r in rows] == [(3, 3), (3, 1), (5, 3), (5, 1)]
  for r in rows:
    assert r["updates_per_s"] > 0 and r["ms_per_update"] > 0 and r["batch_size"] == 4
    assert abs(r["updates_per_s"] * r["ms_per_update"] - 1e3) < 1e-6 * 1e3
  assert "ms/update" in proc.stdout


def test_benchmark_learner_refuses_bad_counts():
  proc = _run(TINY + ["--num_samples=0"])
  assert proc.returncode != 0 and "--num_samples >= 1" in proc.stderr
