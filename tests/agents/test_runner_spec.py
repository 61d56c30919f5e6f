"""What a workdir's recorded spec (experiment.json) does on a relaunch, and what a bad one does."""

import dataclasses
import logging
import os

import pytest

from repmatters.agents import experiment
from repmatters.agents import runner
from repmatters.agents import warm_start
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


@pytest.mark.parametrize("changes,message", [
    ({"task": "nosuch"}, r"unknown task 'nosuch': choose one of point_mass, lift, push, stack"),
    ({"inputs": "pixel"}, r"--inputs='pixel' is neither state, pixels nor a representation: "
                          r"unknown representation 'pixel'"),
    ({"aux_tasks": "handcraft"}, r"--aux_tasks='handcraft' is neither handcrafted, none nor a "
                                 r"representation"),
    ({"num_envs": 0}, r"--num_envs=0 must be >= 1"),
    ({"episode_length": -1}, r"--episode_length=-1 must be >= 0"),
    ({"overrides": ["batch_size=0"]}, r"batch_size=0 must be >= 1"),
])
def test_a_bad_spec_fails_before_anything_is_written(tmp_path, changes, message):
  workdir = str(tmp_path / "run")
  with pytest.raises(ValueError, match=message):
    runner.run_training(dataclasses.replace(SPEC, **changes), workdir, PER_CHUNK, progress=False)
  assert not os.path.exists(workdir)


@pytest.mark.parametrize("kwargs,message", [
    ({"total_env_steps": -5}, r"total_env_steps=-5 must be >= 0"),
    ({"stop_after_s": -1.0}, r"stop_after_s=-1.0 must be >= 0"),
    ({"eval_every_chunks": -1}, r"eval_every_chunks=-1 must be >= 0"),
    ({"eval_from_env_steps": 1000}, r"eval_from_env_steps=1000 needs in-training evaluations"),
    ({"checkpoint_every_s": 0.0}, r"checkpoint_every_s=0.0 must be > 0"),
    ({"stop_at_success": 1.5}, r"stop_at_success=1.5 must be in \[0, 1\]"),
    ({"stop_at_success": 0.8}, r"stop_at_success=0.8 needs in-training evaluations"),
    ({"num_devices": 99}, r"num_devices=99 but \d+ devices are available"),
])
def test_bad_run_arguments_fail_before_anything_is_written(tmp_path, kwargs, message):
  workdir = str(tmp_path / "run")
  kwargs = {"total_env_steps": PER_CHUNK, **kwargs}
  with pytest.raises(ValueError, match=message):
    runner.run_training(SPEC, workdir, progress=False, **kwargs)
  assert not os.path.exists(workdir)


def test_a_warm_start_for_a_workdir_that_resumes_is_ignored_out_loud(tmp_path, caplog):
  workdir = str(tmp_path / "run")
  runner.run_training(SPEC, workdir, PER_CHUNK, progress=False)
  path = str(tmp_path / "ws.npz")
  warm_start.export(workdir, path)
  with caplog.at_level(logging.WARNING):
    out = runner.run_training(SPEC, workdir, 2 * PER_CHUNK, progress=False, warm_start=path)
  assert out["env_steps"] == 2 * PER_CHUNK
  assert "ignoring --warm_start=%s: %s has a checkpoint" % (path, workdir) in caplog.text


def test_evaluation_checks_its_envs_first_and_makes_its_output_folder(tmp_path):
  workdir = str(tmp_path / "run")
  runner.run_training(SPEC, workdir, PER_CHUNK, progress=False)
  with pytest.raises(ValueError, match=r"num_envs=0 must be >= 1"):
    runner.run_evaluation(workdir, num_envs=0)
  with pytest.raises(ValueError, match="either scheduled .* or a fixed schedule"):
    runner.run_evaluation(workdir, num_envs=2, scheduled=True, schedule=["reach"])
  with pytest.raises(ValueError, match=r"schedule tasks \['lift'\] are not tasks of .*; its tasks: "):
    runner.run_evaluation(workdir, num_envs=2, schedule=["lift"])
  output = str(tmp_path / "new" / "folder" / "eval.json")
  out = runner.run_evaluation(workdir, num_envs=2, all_tasks=False, output=output)
  assert out["json"] == output and os.path.isfile(output)
  # A fixed plan instead of a table (the CLI's --schedule); its last task holds for the
  # episode's second segment.
  out = runner.run_evaluation(workdir, num_envs=2, schedule=["near"], output=output)
  assert out["intentions"] == "fixed schedule" and out["schedule"] == ["near"]
  assert out["scheduled_sequences"] == {"near > near": 2} and set(out["tasks"]) == {"reach"}
  with pytest.raises(ValueError, match="longer than the episode's 2 segments"):
    runner.run_evaluation(workdir, num_envs=2, schedule=["near", "right", "reach"])


def test_a_missing_representation_checkpoint_leaves_no_workdir(tmp_path):
  workdir = str(tmp_path / "run")
  spec = dataclasses.replace(SPEC, inputs="beta_vae_entangled",
                             representation_dir=str(tmp_path / "typo"))
  with pytest.raises(FileNotFoundError, match="no checkpoint under"):
    runner.run_training(spec, workdir, PER_CHUNK, progress=False)
  assert not os.path.exists(workdir) and not os.path.exists(tmp_path / "typo")
