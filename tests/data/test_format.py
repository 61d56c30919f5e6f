"""Shards, manifest, checksums, splits, behaviour plans and coverage on synthetic data (no jit)."""

import json
import os

import numpy as np
import pytest
from PIL import Image

from repmatters.data import coverage
from repmatters.data import generate
from repmatters.data import reader
from repmatters.data import shards
from repmatters.data import states
from repmatters.sim import scene


def write_synthetic(directory, num_episodes=25, length=3, shard_episodes=10, nan_from=None,
                    lifted_green_steps=0):
  """A dataset directory of random arrays in the real format; returns its manifest."""
  rng = np.random.default_rng(0)
  os.makedirs(directory, exist_ok=True)
  num_shards = -(-num_episodes // shard_episodes)
  manifest = {"format": shards.FORMAT, "version": shards.VERSION, "config": {},
              "num_episodes": num_episodes, "episode_length": length,
              "shard_episodes": shard_episodes, "num_shards": num_shards, "complete": True,
              "num_steps": num_episodes * length, "shards": {},
              "factor_names": list(states.FACTOR_NAMES), "reward_names": list(states.REWARD_NAMES),
              "mode_names": list(generate.MODES), "cameras": list(scene.CAMERA_NAMES),
              "model": {"cube_rest_z": scene.CUBE_REST_Z}, "render": {"image_size": 16}}
  lifted_left = lifted_green_steps
  for i in range(num_shards):
    lo, hi = i * shard_episodes, min((i + 1) * shard_episodes, num_episodes)
    n = (hi - lo) * length
    a = {k: rng.normal(size=(n,) + tuple(s)).astype(d) for k, (d, s) in shards.STEP_FIELDS.items()
         if d == "float32"}
    a["cube_pos"][:, :, 2] = scene.CUBE_REST_Z
    take = min(lifted_left, n)
    a["cube_pos"][:take, 0, 2] = scene.CUBE_REST_Z + 0.05
    lifted_left -= take
    a["gripper"] = rng.uniform(0, 0.085, n).astype(np.float32)
    a["phase"] = np.zeros(n, np.int8)
    a["episode"] = np.repeat(np.arange(lo, hi, dtype=np.int32), length)
    a["step"] = np.tile(np.arange(length, dtype=np.int32), hi - lo)
    a.update(ep_id=np.arange(lo, hi, dtype=np.int32), ep_domain=np.zeros(hi - lo, np.int8),
             ep_mode=(np.arange(lo, hi) % len(generate.MODES)).astype(np.int8),
             ep_perm=np.tile(np.arange(3, dtype=np.int8), (hi - lo, 1)),
             ep_noise=np.zeros(hi - lo, np.float32),
             ep_valid=np.full(hi - lo, length, np.int32))
    if nan_from is not None and lo == 0:
      a["ep_valid"][0] = nan_from
    rec = shards.write_shard(str(directory), i, a)
    rec["episodes"] = [lo, hi]
    manifest["shards"][rec["name"]] = rec
  shards.write_manifest(str(directory), manifest)
  return manifest


def test_shard_round_trip_and_checksum(tmp_path):
  m = write_synthetic(tmp_path)
  rec = m["shards"]["shard_00001.npz"]
  assert rec["sha256"] == shards.sha256_file(str(tmp_path / "shard_00001.npz"))
  assert rec["bytes"] == os.path.getsize(tmp_path / "shard_00001.npz")
  a = shards.load_shard(str(tmp_path), rec)
  assert a["qpos"].shape == (30, 30) and a["qpos"].dtype == np.float32
  np.testing.assert_array_equal(a["ep_id"], np.arange(10, 20))
  assert not any(f.endswith(".tmp") for f in os.listdir(tmp_path))


@pytest.mark.parametrize("damage", ["truncate", "flip", "delete", "garbage"])
def test_corrupted_shard_is_named(tmp_path, damage):
  write_synthetic(tmp_path)
  path = tmp_path / "shard_00002.npz"
  raw = path.read_bytes()
  if damage == "truncate":
    path.write_bytes(raw[:len(raw) // 2])
  elif damage == "flip":
    path.write_bytes(raw[:100] + bytes([raw[100] ^ 0xFF]) + raw[101:])
  elif damage == "delete":
    path.unlink()
  else:
    path.write_bytes(b"\0" * len(raw))
  with pytest.raises(shards.CorruptShardError, match="shard_00002.npz") as e:
    reader.Dataset(str(tmp_path))
  assert e.value.shard == "shard_00002.npz"
  if damage == "garbage":  # same size: without the checksum it still fails to parse, by name
    with pytest.raises(shards.CorruptShardError, match="shard_00002.npz.*unreadable"):
      reader.Dataset(str(tmp_path), verify=False)


def test_manifest_errors(tmp_path):
  with pytest.raises(FileNotFoundError, match="manifest.json"):
    reader.Dataset(str(tmp_path))
  (tmp_path / "manifest.json").write_text(json.dumps({"format": "other", "version": 1}))
  with pytest.raises(ValueError, match="format"):
    reader.Dataset(str(tmp_path))


def test_wrong_ids_in_shard_detected(tmp_path):
  m = write_synthetic(tmp_path, num_episodes=4, shard_episodes=2)
  rec = m["shards"]["shard_00001.npz"]
  a = shards.load_shard(str(tmp_path), rec)
  a["episode"] = a["episode"][::-1].copy()
  rec2 = shards.write_shard(str(tmp_path), 1, a)
  m["shards"]["shard_00001.npz"].update(rec2)
  shards.write_manifest(str(tmp_path), m)
  with pytest.raises(shards.CorruptShardError, match="shard_00001.npz.*ids"):
    reader.Dataset(str(tmp_path))


def test_splits_and_valid_steps(tmp_path):
  write_synthetic(tmp_path, num_episodes=45, length=3, nan_from=1)
  ds = reader.Dataset(str(tmp_path))
  ids = {s: set(ds.episodes["ep_id"][ds.split_rows(s)].tolist()) for s in reader.SPLITS}
  assert ids["eval"] == {18, 38} and ids["test"] == {19, 39}
  assert not ids["train"] & (ids["eval"] | ids["test"])
  assert ids["train"] | ids["eval"] | ids["test"] == ids["all"] == set(range(45))
  steps = ds.valid_steps(np.array([0, 1]))
  np.testing.assert_array_equal(steps, [0, 3, 4, 5])          # episode 0 went NaN after step 0
  np.testing.assert_array_equal(ds.factors(np.array([4]))[0, :3], ds.steps["cube_pos"][4, 0])


def test_episode_arrays_mark_nan_physics():
  t = 6
  outs = {k: np.zeros((1, t) + tuple(s), d) for k, (d, s) in shards.STEP_FIELDS.items()
          if k not in ("episode", "step")}
  outs["qvel"][0, 4:] = np.nan
  plan = {"domain": [0], "mode": [1], "perm": np.zeros((1, 3)), "noise": [0.0]}
  ep = generate._episode_arrays(outs, 0, 7, plan, t)  # pylint: disable=protected-access
  assert ep["ep_valid"] == 4 and ep["ep_id"] == 7
  np.testing.assert_array_equal(ep["step"], np.arange(t))


def test_episode_plans():
  cfg = generate.GenerateConfig(num_episodes=3000, seed=3, noise=0.2, random_fraction=0.1,
                                swap_fraction=0.3, domains=("lift", "push"))
  p = generate.episode_plans(cfg, np.arange(3000))
  sub = generate.episode_plans(cfg, [1234, 7])                 # depends on (seed, id) only
  for k in p:
    np.testing.assert_array_equal(sub[k], p[k][[1234, 7]])
  other = generate.episode_plans(generate.GenerateConfig(seed=4), np.arange(3000))
  assert np.mean(other["mode"] != p["mode"]) > 0.3
  np.testing.assert_array_equal(p["domain"], np.where(np.arange(3000) % 2 == 0, 0, 2))
  frac = np.bincount(p["mode"], minlength=5) / 3000.0
  np.testing.assert_allclose(frac, [0.9 * 0.55, 0.9 * 0.15, 0.9 * 0.15, 0.9 * 0.15, 0.1],
                             atol=0.03)
  swapped = np.any(p["perm"] != np.arange(3), 1)
  assert not swapped[p["mode"] == generate.RANDOM].any()
  assert abs(swapped[p["mode"] != generate.RANDOM].mean() - 0.3 * 5 / 6) < 0.04
  assert np.all(np.sort(p["perm"], 1) == np.arange(3))
  assert 0 <= p["noise"].min() and p["noise"].max() <= 0.4 and abs(p["noise"].mean() - 0.2) < 0.02
  assert p["drop_delay"].min() >= 2 and np.all((0.7 <= p["rho"]) & (p["rho"] < 0.97))


def test_config_validation_and_compatibility():
  with pytest.raises(ValueError, match="domains"):
    generate.GenerateConfig(domains=("pour",))
  with pytest.raises(ValueError, match="mode_weights"):
    generate.GenerateConfig(mode_weights=(0, 0, 0, 0))
  with pytest.raises(ValueError, match="cameras"):
    generate.GenerateConfig(check_cameras=("top",))
  cfg = generate.GenerateConfig(num_episodes=250, shard_episodes=100)
  assert cfg.num_shards == 3 and cfg.shard_range(2) == (200, 250)
  a = cfg.to_dict()
  generate._compatible(a, dict(a, num_episodes=999))  # pylint: disable=protected-access
  with pytest.raises(ValueError, match="noise"):
    generate._compatible(a, dict(a, noise=0.3))  # pylint: disable=protected-access


def test_coverage_summary(tmp_path):
  write_synthetic(tmp_path / "ds", num_episodes=5, length=4, shard_episodes=2,
                  lifted_green_steps=7)
  png = tmp_path / "cov.png"
  s = coverage.summarise(str(tmp_path / "ds"), str(png))
  assert s["steps"] == 20 and s["episodes"] == 5
  assert s["lifted_steps"] == {"green": 7, "yellow": 0, "blue": 0}
  assert s["episodes_per_mode"] == {"full": 1, "reach": 1, "grasp": 1, "drop": 1, "random": 1}
  im = np.asarray(Image.open(png))
  assert im.shape[0] > 500 and im.shape[1] > 500 and im.std() > 5
