"""train_agent.py's flag errors: usage errors that say which flag, before anything runs."""

import json
import os
import subprocess
import sys

import pytest

from tests import signal_helpers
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


def test_representation_dims_that_are_not_indices_are_a_usage_error(tmp_path):
  proc = _train_agent(tmp_path, "--inputs=colour_segmentation", "--representation_dims=80,y",
                      "--workdir=runs/x")
  assert proc.returncode != 0
  assert "--representation_dims: give indices into the full embedding, e.g. 80,56" in proc.stderr
  assert "Traceback" not in proc.stderr and not os.path.exists(tmp_path / "runs")


SPEC_CHECK = """
import sys
from absl import flags
from repmatters.agents import spec_flags
from tests.experiments._load import load
train_agent, run_sweep = load("train_agent"), load("run_sweep")  # train_agent defines the flags
argv = sys.argv[1:]
for given in (argv, []):
  flags.FLAGS.unparse_flags()
  flags.FLAGS(["train_agent"] + given + ["--seed=3"])
  ours, sweeps = spec_flags.spec_from_flags().to_dict(), run_sweep.launch_spec(given, 3).to_dict()
  assert ours == sweeps, {k: (ours[k], sweeps[k]) for k in ours if ours[k] != sweeps[k]}
print("same")
"""


@pytest.mark.parametrize("size", ["--representation_size=16", "--representation_dims=80,56"])
def test_run_sweep_reads_the_spec_train_agent_builds(size):
  # run_sweep compares a workdir's experiment.json with the spec its flags would make; it must
  # build that spec as train_agent does, defaults included.
  argv = ["--task=push", "--inputs=monet", "--representation_dir=/r", size,
          "--num_envs=64", "--override=batch_size=16", "--override=eval_envs=4",
          "--env_override=impratio=2", "--cameras=front_left,back_left", "--image_size=32",
          "--episode_length=100", "--aux_tasks=none", "--scheduler=uniform", "--physics=jax"]
  env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false", JAX_PLATFORMS="cpu")
  proc = subprocess.run([sys.executable, "-c", SPEC_CHECK] + argv, cwd=ROOT, env=env,
                        capture_output=True, text=True, timeout=300)
  assert proc.returncode == 0 and proc.stdout.strip() == "same", proc.stderr[-2000:]


def test_sigterm_saves_the_chunk_under_way_and_exits_143(tmp_path):
  env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false", JAX_PLATFORMS="cpu")
  workdir = tmp_path / "run"
  tiny = ["--override=%s" % o for o in (
      "policy_torso_size=16", "policy_head_size=16", "critic_torso_size=16",
      "critic_head_size=16", "batch_size=8", "num_samples=4", "unroll_length=4",
      "iterations_per_chunk=4", "updates_per_iteration=2", "min_replay_steps=32",
      "replay_capacity=256", "switch_every=4")]
  proc = subprocess.Popen(
      [sys.executable, os.path.join(ROOT, "experiments/train_agent.py"), "--task=point_mass",
       "--num_envs=8", "--episode_length=8", "--total_env_steps=100000000", "--progress=false",
       "--checkpoint_every_s=1e9", "--workdir=%s" % workdir] + tiny,
      cwd=tmp_path, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
  stdout, stderr = signal_helpers.signal_after_rows(proc, workdir / "chunks.csv")
  assert proc.returncode == 143, stderr[-2000:]
  summary = json.loads(stdout[stdout.index("{"):])
  assert summary["stopped_by"] == "SIGTERM"
  assert "SIGTERM received, stopping after the step under way and saving" in stderr
  assert "checkpoint saved" in stderr
  saved = sorted(int(s) for s in os.listdir(workdir / "checkpoints"))
  assert saved == [int(summary["env_steps"])]
