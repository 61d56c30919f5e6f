"""Data-parallel training on 4 virtual CPU devices (run in a subprocess: the rest of the suite
keeps one device). See sharding_check.py for the checks themselves."""

import os
import subprocess
import sys

from repmatters import cpu_flags

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def _check(names, *args):
  env = dict(os.environ)
  env["XLA_FLAGS"] = cpu_flags.with_flag(env.get("XLA_FLAGS", ""),
                                         "--xla_force_host_platform_device_count=4")
  env["JAX_PLATFORMS"] = "cpu"
  proc = subprocess.run([sys.executable, os.path.join(HERE, "sharding_check.py"), names]
                        + list(args), cwd=ROOT, env=env, capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
  for name in names.split(","):
    assert "OK %s" % name in proc.stdout, proc.stdout


def test_sharded_update_equals_single_device_and_training_runs_sharded():
  """(a) update on a 4-way sharded batch == single-device update; (b) chunks on 4 devices keep
  env / replay / scheduler state sharded; (c) bad divisibility is a clear error."""
  _check("update,train,divisibility")


def test_run_training_on_four_devices_resumes(tmp_path):
  """run_training(num_devices=4): train, checkpoint, restore and re-shard, continue."""
  _check("run", str(tmp_path / "run"))


def test_representation_training_step_is_data_parallel():
  """train_representation.py --num_devices: a 4-way split batch gives the single-device step."""
  _check("representation")
