"""rollout.py checks its flags before any rollout: clear usage errors, no tracebacks."""

import os
import subprocess
import sys

import pytest

from tests.experiments._load import ROOT

# A cheap rollout, should the check come after lift's.
CHEAP = ["--num_envs=1", "--episode_length=1", "--chunk=1", "--gif="]


@pytest.mark.parametrize("args,message", [
    (["--episode_length=0"], "--episode_length must be >= 1, got 0"),
    (["--num_envs=0"], "--num_envs must be >= 1, got 0"),
    (["--env_override=episode_length=5"],
     "--env_override=episode_length=...: rollout sets episode_length from --episode_length"),
    (["--env_override=impl=jax"], "rollout sets impl from --impl"),
    (["--env_override=nosuch=1"], "--env_override: unknown env config key 'nosuch'"),
    (["--tasks=lift,nosuch"], "--tasks: unknown task(s) ['nosuch']; choose from lift, push, stack"),
    (["--gif=runs/{domain}.gif"], "--gif='runs/{domain}.gif': its only {field} is {task}"),
    (["--json_out=" + ROOT], "--json_out=%s is a directory: give a file path" % ROOT),
])
def test_bad_flags_are_usage_errors(args, message):
  proc = subprocess.run([sys.executable, os.path.join("experiments", "rollout.py")] + CHEAP + args,
                        cwd=ROOT, env=dict(os.environ, JAX_PLATFORMS="cpu"),
                        capture_output=True, text=True, timeout=300)
  assert proc.returncode == 1 and message in proc.stderr, proc.stderr[-2000:]
  assert "Traceback" not in proc.stderr and "success at episode end" not in proc.stdout
