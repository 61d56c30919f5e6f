"""The benchmarks check their flags before measuring: a bad --json_out or count fails at once."""

import os
import subprocess
import sys

import pytest

from tests.experiments._load import ROOT

# Each with the flags of its cheapest run, should the check come too late.
BENCHMARKS = {
    "benchmark_agent.py": ["--task=point_mass", "--num_envs=2", "--num_seeds=1", "--chunks=1"],
    "benchmark_env.py": ["--num_envs=1", "--steps=1", "--repeats=1"],
    "benchmark_learner.py": ["--task=point_mass", "--updates_per_call=1", "--calls=1"],
    "benchmark_render.py": ["--num_envs=1", "--repeats=1", "--steps=1", "--image_size=8"],
}


def _run(binary, args):
  return subprocess.run([sys.executable, os.path.join("experiments", binary)] + args, cwd=ROOT,
                        env=dict(os.environ, JAX_PLATFORMS="cpu"), capture_output=True,
                        text=True, timeout=300)


@pytest.mark.parametrize("binary", sorted(BENCHMARKS))
def test_an_unusable_json_out_fails_before_measuring(binary, tmp_path):
  blocker = tmp_path / "a_file"
  blocker.write_text("")
  proc = _run(binary, BENCHMARKS[binary] + ["--json_out=%s" % (blocker / "b.jsonl")])
  assert proc.returncode == 1, proc.stderr[-2000:]
  assert "--json_out=%s: cannot make its folder" % (blocker / "b.jsonl") in proc.stderr, \
      proc.stderr[-2000:]
  assert "Traceback" not in proc.stderr and "env-steps/s" not in proc.stdout
  proc = _run(binary, BENCHMARKS[binary] + ["--json_out=%s" % tmp_path])
  assert proc.returncode == 1 and "is a directory: give a file path" in proc.stderr


@pytest.mark.parametrize("binary,flag", [("benchmark_env.py", "--repeats"),
                                         ("benchmark_env.py", "--steps"),
                                         ("benchmark_render.py", "--repeats"),
                                         ("benchmark_agent.py", "--chunks"),
                                         ("benchmark_learner.py", "--calls")])
def test_no_timed_runs_is_a_usage_error(binary, flag):
  proc = _run(binary, BENCHMARKS[binary] + [flag + "=0"])
  assert proc.returncode == 1 and "%s must be >= 1, got 0" % flag in proc.stderr, \
      proc.stderr[-2000:]
  assert "Traceback" not in proc.stderr
