"""generate(): sizes it cannot use are refused before anything is written; an output directory
whose manifest has no finished shard (a run that failed at once) accepts a new config."""

import dataclasses
import os

import pytest

from repmatters.data import generate
from repmatters.data import shards

TINY = generate.GenerateConfig(num_episodes=4, episode_length=20, shard_episodes=2)


class _Stop(Exception):
  """Raised by the log callback to stop generate() before it simulates anything."""


@pytest.mark.parametrize("kwargs, match", [
    (dict(num_envs=0), "num_envs must be >= 1, got 0 \\(--num_envs\\)"),
    (dict(num_envs=-3), "num_envs must be >= 1"),
    (dict(chunk=0), "chunk must be >= 1"),
    (dict(image_size=0), "image_size must be >= 1"),
    (dict(max_shards=0), "max_shards must be >= 1 or None"),
])
def test_bad_sizes_fail_before_the_output_directory_is_written(tmp_path, kwargs, match):
  out = tmp_path / "out"
  with pytest.raises(ValueError, match=match):
    generate.generate(str(out), TINY, impl="jax", progress=False, **kwargs)
  assert not out.exists()


@pytest.mark.parametrize("field", ["num_episodes", "episode_length", "shard_episodes",
                                   "check_size"])
def test_config_sizes_name_their_field(field):
  with pytest.raises(ValueError, match="%s must be >= 1, got 0 \\(--%s\\)" % (field, field)):
    dataclasses.replace(TINY, **{field: 0})


def _old_manifest(out_dir, config, shard_records):
  os.makedirs(out_dir, exist_ok=True)
  shards.write_manifest(out_dir, {"format": shards.FORMAT, "version": shards.VERSION,
                                  "config": config.to_dict(), "shards": shard_records,
                                  "runs": []})


def test_a_manifest_without_finished_shards_accepts_a_new_config(tmp_path):
  out = str(tmp_path / "out")
  _old_manifest(out, TINY, {})
  lines = []

  def log(line):
    lines.append(line)
    raise _Stop()

  with pytest.raises(_Stop):
    generate.generate(out, dataclasses.replace(TINY, episode_length=10), num_envs=2, impl="jax",
                      progress=False, log=log)
  assert "starting over" in lines[0] and "episode_length" in lines[0]


def test_a_manifest_with_finished_shards_still_refuses_a_new_config(tmp_path):
  out = str(tmp_path / "out")
  _old_manifest(out, TINY, {"shard_00000.npz": {"index": 0, "episodes": [0, 2]}})
  with pytest.raises(ValueError, match="different config.*episode_length.*use another --out_dir"):
    generate.generate(out, dataclasses.replace(TINY, episode_length=10), num_envs=2, impl="jax",
                      progress=False)
