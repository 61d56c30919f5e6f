"""experiments/benchmark_agent.py on CPU: the plain program and a population of two, timed."""

import json
import os
import subprocess
import sys

from tests.agents.test_end_to_end import ROOT, TINY

# TINY's training flags less the ones the benchmark does not take.
BENCH_FLAGS = [f for f in TINY if not f.startswith(("--scheduler", "--progress"))]


def _bench(args, timeout=400):
  return subprocess.run([sys.executable, "experiments/benchmark_agent.py"] + args, cwd=ROOT,
                        env=dict(os.environ, JAX_PLATFORMS="cpu"), capture_output=True,
                        text=True, timeout=timeout)


def _bench_rows(out_json, args):
  """Runs the benchmark on BENCH_FLAGS + args (so args' overrides win), asserts it succeeded;
  (its JSON rows, proc)."""
  proc = _bench(["--json_out=" + out_json] + BENCH_FLAGS + args)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
  with open(out_json) as f:
    return [json.loads(line) for line in f], proc


def test_benchmark_times_each_population_size(tmp_path):
  out_json = str(tmp_path / "new" / "bench.jsonl")  # a folder made up front
  rows, proc = _bench_rows(out_json, ["--num_seeds=1,2", "--chunks=1"])
  assert [r["num_seeds"] for r in rows] == [1, 2]
  for r in rows:
    # The learner ran in the timed chunk (after the replay warm-up), and the totals are the
    # per-member figures times the population size.
    assert r["updates_per_s_per_member"] > 0 and r["env_steps_per_s_per_member"] > 0
    assert abs(r["env_steps_per_s"] - r["num_seeds"] * r["env_steps_per_s_per_member"]) < 1e-6 * r["env_steps_per_s"]
    assert r["warmup_chunks"] >= 1 and r["num_envs_per_member"] == 8
  assert "num_seeds" in proc.stdout and "per member" in proc.stdout


def test_benchmark_refuses_bad_sizes():
  proc = _bench(["--num_seeds=0", "--task=point_mass"], timeout=200)
  assert proc.returncode != 0 and "must be >= 1" in proc.stderr


def test_benchmark_acting_only_program_ends_its_warm_up(tmp_path):
  """updates_per_iteration=0 (acting alone) warms up as the full program does, not 50 chunks."""
  (row,), _ = _bench_rows(str(tmp_path / "bench.jsonl"), [
      "--num_seeds=1", "--chunks=1", "--override=updates_per_iteration=0"])
  assert row["updates_per_s"] == 0 and row["env_steps_per_s"] > 0
  assert 1 <= row["warmup_chunks"] < 50


def test_benchmark_times_a_pixel_agent(tmp_path):
  """--inputs / --image_size reach the spec: the pixel program is the one timed."""
  (row,), _ = _bench_rows(str(tmp_path / "bench.jsonl"), [
      "--num_seeds=1", "--chunks=1", "--inputs=pixels", "--image_size=8",
      "--override=conv_channels=4:4:4"])
  assert row["inputs"] == "pixels" and row["image_size"] == 8
  assert row["updates_per_s"] > 0 and row["env_steps_per_s"] > 0


def test_benchmark_times_each_acting_shape(tmp_path):
  """--acting_shapes=NxU builds and times N envs acting U steps per iteration, in turn."""
  rows, proc = _bench_rows(str(tmp_path / "bench.jsonl"), [
      "--num_seeds=1", "--chunks=1", "--acting_shapes=8x8,16x4"])
  assert [(r["num_envs_per_member"], r["unroll_length"]) for r in rows] == [(8, 8), (16, 4)]
  # Both shapes step 64 env steps per iteration, so their chunks are the same size.
  assert [r["steps_per_chunk"] for r in rows] == [4 * 64, 4 * 64]
  assert all(r["updates_per_s"] > 0 for r in rows)
  assert "16x4" in proc.stdout


def test_benchmark_refuses_a_bad_acting_shape():
  proc = _bench(["--num_seeds=1", "--task=point_mass", "--acting_shapes=1024:4"], timeout=200)
  assert proc.returncode != 0 and "is not NxU" in proc.stderr
