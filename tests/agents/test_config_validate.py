"""Config.validate: a config no run can use fails up front, naming each bad field."""

import pytest

from repmatters.agents import experiment
from repmatters.agents.config import Config


def test_the_default_config_and_the_pixel_one_are_valid():
  assert Config().validate() == Config()
  experiment.make_config(experiment.Spec(inputs="pixels"))


@pytest.mark.parametrize("changes,message", [
    ({"iterations_per_chunk": 0}, r"iterations_per_chunk=0 must be >= 1"),
    ({"eval_envs": 0}, r"eval_envs=0 must be >= 1"),
    ({"batch_size": 0}, r"batch_size=0 must be >= 1"),
    ({"num_envs": -3}, r"num_envs=-3 must be >= 1"),
    ({"updates_per_iteration": -1}, r"updates_per_iteration=-1 must be >= 0"),
    ({"learning_rate": 0.0}, r"learning_rate=0.0 must be > 0"),
    ({"discount": 1.5}, r"discount=1.5 must lie in \(0, 1\]"),
    ({"main_task_fraction": -0.1}, r"main_task_fraction=-0.1 must lie in \[0, 1\]"),
    ({"scheduler": "sacqq"}, r"scheduler='sacqq' must be one of uniform, sacq, sacq_improved"),
    ({"sampled_q_dtype": "float16"}, r"sampled_q_dtype='float16' must be one of"),
    ({"conv_kernels": (4, 3)}, r"must be positive and of one length"),
    ({"scheduler_prefix_length": -2}, r"scheduler_prefix_length=-2 must be >= -1"),
    ({"min_replay_steps": 10, "replay_capacity": 5}, r"the learner would never start"),
])
def test_each_bad_field_is_named(changes, message):
  with pytest.raises(ValueError, match="^bad agent config: .*" + message):
    Config(**changes).validate()


def test_all_bad_fields_are_listed_at_once():
  with pytest.raises(ValueError, match=r"batch_size=0 .*; num_envs=0 "):
    Config(batch_size=0, num_envs=0).validate()


def test_updates_per_iteration_zero_is_acting_alone_and_allowed():
  Config(updates_per_iteration=0, min_replay_steps=0).validate()


def test_an_override_to_a_bad_value_fails_in_make_config():
  with pytest.raises(ValueError, match="iterations_per_chunk=0 must be >= 1"):
    experiment.make_config(experiment.Spec(overrides=["iterations_per_chunk=0"]))
