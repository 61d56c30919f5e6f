"""train_agent.py's flag errors: usage errors that say which flag, before anything runs."""

import os
import subprocess
import sys

from tests.experiments._load import ROOT


def _train_agent(tmp_path, *flags):
  env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false", JAX_PLATFORMS="cpu")
  return subprocess.run(
      [sys.executable, os.path.join(ROOT, "experiments/train_agent.py"), "--task=point_mass",
       "--num_envs=2", "--total_env_steps=4", "--progress=false"] + list(flags),
      cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)


def test_a_workdir_template_with_an_unknown_field_is_a_usage_error(tmp_path):
  proc = _train_agent(tmp_path, "--workdir=runs/x_{sed}")
  assert proc.returncode != 0
  assert ("--workdir='runs/x_{sed}': its {fields} may be only {task}, {inputs}, {scheduler} and "
          "{seed} (KeyError: 'sed')") in proc.stderr
  assert not os.path.exists(tmp_path / "runs")
