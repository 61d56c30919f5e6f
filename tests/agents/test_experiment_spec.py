"""Experiment specs carry the sim settings a run trained with (env_overrides)."""

import json

import pytest

from repmatters.agents import experiment
from repmatters.sim import env as env_lib


def test_env_overrides_round_trip_and_reach_the_env(tmp_path):
  spec = experiment.Spec(task="lift", physics="jax",
                         env_overrides=["impratio=3", "solver_iterations=7"])
  experiment.write_spec(str(tmp_path), spec)
  back = experiment.read_spec(str(tmp_path))
  assert back.env_overrides == ["impratio=3", "solver_iterations=7"]
  env = experiment.make_env(back, with_cameras=False)
  assert env.config.impratio == 3.0 and env.mj_model.opt.impratio == 3.0
  assert env.config.solver_iterations == 7 and env.mj_model.opt.iterations == 7
  # No overrides: the scene's defaults.
  env = experiment.make_env(experiment.Spec(task="lift", physics="jax"), with_cameras=False)
  assert env.mj_model.opt.impratio == env_lib.default_config().impratio


def test_specs_written_before_env_overrides_keep_their_physics(tmp_path):
  legacy = experiment.Spec(task="lift").to_dict()
  del legacy["env_overrides"]
  with open(tmp_path / experiment.SPEC_FILE, "w") as f:
    json.dump(legacy, f)
  spec = experiment.read_spec(str(tmp_path))
  assert tuple(spec.env_overrides) == experiment.LEGACY_ENV_OVERRIDES
  assert env_lib.parse_overrides(spec.env_overrides) == {"impratio": 1.0,
                                                                "solver_iterations": 5}


def test_parse_env_overrides_types_and_errors():
  parsed = env_lib.parse_overrides(["impratio=2.5", "solver_iterations=12.0",
                                           "impl=jax"])
  assert parsed == {"impratio": 2.5, "solver_iterations": 12, "impl": "jax"}
  assert isinstance(parsed["solver_iterations"], int)
  with pytest.raises(ValueError, match="unknown env config key"):
    env_lib.parse_overrides(["impratoi=2"])
  with pytest.raises(ValueError, match="name=value"):
    env_lib.parse_overrides(["impratio"])
  with pytest.raises(ValueError, match="^env config key 'solver_iterations': cannot read '2.5'"):
    env_lib.parse_overrides(["solver_iterations=2.5"])
  with pytest.raises(ValueError, match="point_mass"):
    experiment.make_env(experiment.Spec(task="point_mass", env_overrides=["impratio=2"]))


def test_push_specs_name_their_layout(tmp_path):
  """New push specs pin today's default; push specs written before it keep the shared layout."""
  spec = experiment.Spec(task="push", physics="jax")
  assert spec.env_overrides == ["push_layout=unsolved"]
  assert experiment.Spec(task="lift").env_overrides == []
  chosen = experiment.Spec(task="push", env_overrides=["push_layout=shared", "impratio=3"])
  assert chosen.env_overrides == ["push_layout=shared", "impratio=3"]
  experiment.write_spec(str(tmp_path), spec)
  assert experiment.read_spec(str(tmp_path)).env_overrides == ["push_layout=unsolved"]
  old = dict(spec.to_dict(), env_overrides=["impratio=10"])     # as written before 2026-12-19
  with open(tmp_path / experiment.SPEC_FILE, "w") as f:
    json.dump(old, f)
  back = experiment.read_spec(str(tmp_path))
  assert back.env_overrides == ["impratio=10", "push_layout=shared"]
  assert experiment.make_env(back, with_cameras=False).config.push_layout == "shared"


def test_evaluation_overrides_replace_only_the_settings_they_name():
  """evaluate.py --env_override sets or replaces named settings; an old push run keeps its
  shared layout and a legacy run its solver iterations when only impratio is overridden."""
  old_push = experiment.Spec.from_dict(dict(experiment.Spec(task="push").to_dict(),
                                            env_overrides=["impratio=1"]))
  assert old_push.env_overrides == ["impratio=1", "push_layout=shared"]
  evaluated = experiment.with_env_overrides(old_push, ["impratio=10"])
  assert evaluated.env_overrides == ["push_layout=shared", "impratio=10"]
  assert experiment.with_env_overrides(old_push, ["push_layout = unsolved"]).env_overrides == [
      "impratio=1", "push_layout = unsolved"]
  legacy = experiment.Spec(task="lift", env_overrides=list(experiment.LEGACY_ENV_OVERRIDES))
  assert env_lib.parse_overrides(experiment.with_env_overrides(legacy, ["impratio=10"])
                                 .env_overrides) == {"impratio": 10.0, "solver_iterations": 5}
  assert experiment.with_env_overrides(legacy, []).env_overrides == list(
      experiment.LEGACY_ENV_OVERRIDES)
