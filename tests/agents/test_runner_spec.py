"""What a workdir's recorded spec (experiment.json) does on a relaunch, and what a bad one does."""

import dataclasses
import os

import pytest

from repmatters.agents import experiment
from repmatters.agents import runner
from tests.agents.test_warm_start import SPEC_OVERRIDES

SPEC = experiment.Spec(task="point_mass", num_envs=8, episode_length=8, overrides=SPEC_OVERRIDES)
PER_CHUNK = 8 * 4 * 4


def test_a_bad_override_fails_before_the_workdir_records_it(tmp_path):
  workdir = str(tmp_path / "run")
  bad = dataclasses.replace(SPEC, overrides=SPEC_OVERRIDES + ["unroll_length=2,batch_size=4"])
  with pytest.raises(ValueError, match=r"unroll_length: .*one name=value per override"):
    runner.run_training(bad, workdir, PER_CHUNK, progress=False)
  assert experiment.read_spec(workdir) is None
  # The corrected launch then starts as asked, not with the rejected spec.
  runner.run_training(SPEC, workdir, PER_CHUNK, progress=False)
  assert experiment.read_spec(workdir).to_dict() == SPEC.to_dict()


def test_a_workdir_without_a_checkpoint_takes_the_new_spec(tmp_path):
  workdir = str(tmp_path / "run")
  experiment.write_spec(workdir, dataclasses.replace(SPEC, num_envs=4))  # a launch that died
  out = runner.run_training(SPEC, workdir, PER_CHUNK, progress=False)
  assert out["env_steps"] == PER_CHUNK  # 8 envs' chunk, not 4's
  assert experiment.read_spec(workdir).num_envs == 8


def test_a_workdir_with_a_checkpoint_resumes_its_own_spec(tmp_path):
  workdir = str(tmp_path / "run")
  runner.run_training(SPEC, workdir, PER_CHUNK, progress=False)
  out = runner.run_training(dataclasses.replace(SPEC, num_envs=4), workdir, 2 * PER_CHUNK,
                            progress=False)
  assert out["env_steps"] == 2 * PER_CHUNK
  assert experiment.read_spec(workdir).num_envs == 8
  assert sorted(os.listdir(os.path.join(workdir, runner.CHECKPOINT_DIR))) == [
      str(PER_CHUNK), str(2 * PER_CHUNK)]
