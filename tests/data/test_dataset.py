"""End to end on CPU: generate tiny datasets once (shared by xdist workers), then read them.

One locked build makes, with the same compiled programs (2 envs, 10-step chunks):
  resumed/     experiments/generate_dataset.py stopped after one shard, then run again
  fresh/       the same config generated in one go (library call)
  repaired/    a copy of fresh/ with shard 1 truncated, then generated again
  behaviours/  two 200-step lift episodes: 'reach' and 'drop', both on permuted cube roles
"""

import dataclasses
import fcntl
import importlib.util
import json
import os
import pathlib
import shutil

from absl import flags
import jax
import numpy as np
import pytest

from repmatters.data import export
from repmatters.data import generate
from repmatters.data import independent
from repmatters.data import reader
from repmatters.data import shards
from repmatters.data import states
from repmatters.sim import expert
from repmatters.sim import scene

ROOT = pathlib.Path(__file__).resolve().parents[2]
CAMS = ("front_left", "back_left")
SIZE = 16
T = 20
TINY = generate.GenerateConfig(num_episodes=4, episode_length=T, shard_episodes=2, seed=0,
                               noise=0.1, random_fraction=0.25, check_cameras=CAMS,
                               check_size=SIZE)
RUN = dict(num_envs=2, impl="jax", chunk=10, progress=False)
BEHAVIOUR = generate.GenerateConfig(num_episodes=2, episode_length=200, shard_episodes=2,
                                    noise=0.0, domains=("lift",), random_fraction=0.0,
                                    swap_fraction=1.0, mode_weights=(0, 1, 0, 1),
                                    check_cameras=CAMS, check_size=SIZE)


def _binary(out_dir, json_out, *extra):
  """Runs experiments/generate_dataset.py in this process (its compiled programs are shared)."""
  spec = importlib.util.spec_from_file_location("generate_dataset_bin",
                                                ROOT / "experiments" / "generate_dataset.py")
  if "_mod" not in _binary.__dict__:
    _binary._mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(_binary._mod)
  argv = ["generate_dataset", "--out_dir=%s" % out_dir, "--num_episodes=4", "--num_envs=2",
          "--episode_length=%d" % T, "--shard_episodes=2", "--seed=0", "--noise=0.1",
          "--random_fraction=0.25", "--impl=jax", "--chunk=10",
          "--check_cameras=%s" % ",".join(CAMS), "--check_size=%d" % SIZE,
          "--image_size=%d" % SIZE, "--preview_frames=2", "--progress=false",
          "--json_out=%s" % json_out] + list(extra)
  flags.FLAGS.unparse_flags()
  flags.FLAGS(argv)
  _binary._mod.main([])
  with open(json_out) as f:
    return json.load(f)


def _behaviour_config():
  """The first seed giving episode 0 'reach' and episode 1 'drop', both on non-green cubes."""
  for seed in range(1000):
    cfg = dataclasses.replace(BEHAVIOUR, seed=seed)
    p = generate.episode_plans(cfg, [0, 1])
    if (list(p["mode"]) == [generate.REACH, generate.DROP] and p["perm"][0, 0] != 0
        and p["perm"][1, 0] != 0):
      return cfg
  raise AssertionError("no seed found")


def _build(root: pathlib.Path):
  info = {}
  resumed = root / "resumed"
  info["run1"] = _binary(resumed, root / "run1.json", "--max_shards=1")
  st = os.stat(resumed / "shard_00000.npz")
  info["shard0_before"] = [st.st_ino, st.st_mtime_ns]
  info["run2"] = _binary(resumed, root / "run2.json")
  st = os.stat(resumed / "shard_00000.npz")
  info["shard0_after"] = [st.st_ino, st.st_mtime_ns]
  generate.generate(str(root / "fresh"), TINY, **RUN)
  shutil.copytree(root / "fresh", root / "repaired")
  path = root / "repaired" / "shard_00001.npz"
  path.write_bytes(path.read_bytes()[:1000])
  log = []
  res = generate.generate(str(root / "repaired"), TINY, log=log.append, **RUN)
  info["repair"] = {k: res[k] for k in ("repaired", "written", "skipped")}
  info["repair"]["log"] = log
  generate.generate(str(root / "behaviours"), _behaviour_config(), **RUN)
  (root / "done.json").write_text(json.dumps(info))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
  base = tmp_path_factory.getbasetemp()
  if os.environ.get("PYTEST_XDIST_WORKER"):
    base = base.parent                                   # shared by the xdist workers
  root = base / "repmatters_data"
  with open(base / "repmatters_data.lock", "w") as lock:
    fcntl.flock(lock, fcntl.LOCK_EX)
    if not (root / "done.json").exists():
      shutil.rmtree(root, ignore_errors=True)
      root.mkdir()
      _build(root)
    info = json.loads((root / "done.json").read_text())
  return root, info


@pytest.fixture(scope="module")
def checked(built):
  """The fresh dataset with the frames rendered during generation."""
  root, _ = built
  return reader.Dataset(str(root / "fresh"), fields=reader.READ_FIELDS + ("check_rgb", "action"))


def _images_at(ds, index, cam):
  return ds.steps["check_rgb"][index, cam]                 # [B, H, W, 3]


def test_rerender_is_bit_exact(checked):
  ds = checked
  src = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=1, split="all")
  cams = set()
  for _ in range(3):
    b = next(src)
    index = b["episode"] * T + b["step"]
    assert isinstance(b["images"], jax.Array) and b["images"].dtype == np.uint8
    np.testing.assert_array_equal(np.asarray(b["images"]), _images_at(ds, index, b["camera"]))
    np.testing.assert_array_equal(np.asarray(b["factors"]), ds.factors(index))
    assert b["factors"].shape == (8, len(states.FACTOR_NAMES))
    cams.update(b["camera"].tolist())
  assert cams == {0, 1}                                      # random camera per frame
  assert ds.steps["check_rgb"].std() > 10                    # real pictures


def test_export_matches_generation_frames(built, checked, tmp_path):
  root, _ = built
  out = export.export_images(str(root / "fresh"), str(tmp_path / "frames.npz"),
                             camera="front_left", image_size=SIZE, batch_size=8, num_frames=12,
                             seed=3)
  z = np.load(out["path"])
  idx = z["episode"] * T + z["step"]
  assert len(np.unique(idx)) == 12 and z["images"].shape == (12, SIZE, SIZE, 3)
  np.testing.assert_array_equal(z["images"], _images_at(checked, idx, 0))
  np.testing.assert_array_equal(z["factors"], checked.factors(idx))
  assert list(z["factor_names"]) == list(states.FACTOR_NAMES)
  # The .npy directory form holds the same arrays.
  out2 = export.export_images(str(root / "fresh"), str(tmp_path / "frames_dir"),
                              camera="front_left", image_size=SIZE, batch_size=8, num_frames=12,
                              seed=3)
  np.testing.assert_array_equal(np.load(os.path.join(out2["path"], "images.npy")), z["images"])
  assert json.load(open(os.path.join(out2["path"], "meta.json")))["frames"] == 12


def test_stored_state_is_consistent(checked):
  ds = checked
  assert ds.num_episodes == 4 and ds.num_steps == 4 * T
  assert np.all(ds.episodes["ep_valid"] == T)
  np.testing.assert_allclose(np.linalg.norm(ds.steps["cube_quat"], axis=-1), 1.0, atol=1e-5)
  assert np.all(ds.steps["cube_quat"][..., 0] >= 0)
  # Cubes start resting in the basket; the gripper starts fully open.
  first = ds.steps["cube_pos"][::T]                          # [E, 3, 3]
  np.testing.assert_allclose(first[..., 2], scene.CUBE_REST_Z, atol=0.005)
  assert np.all(np.abs(first[..., 0] - scene.BASKET_CENTER[0]) < scene.BASKET_HALF)
  np.testing.assert_allclose(ds.steps["gripper"][::T], 2 * scene.FINGER_STROKE, atol=1e-4)
  # Factors are those of qpos: cube positions are the free joints' positions.
  ids = scene.SceneIds(scene.build_mj_model())
  for c in range(3):
    np.testing.assert_allclose(ds.steps["cube_pos"][:, c],
                               ds.steps["qpos"][:, ids.cube_qpos[c]:ids.cube_qpos[c] + 3],
                               atol=1e-6)
  assert np.all(np.abs(ds.steps["action"]) <= 1.0)
  random_rows = np.nonzero(ds.episodes["ep_mode"] == generate.RANDOM)[0]
  assert len(random_rows) >= 1
  for r in range(ds.num_episodes):
    ph = ds.episode(r)["phase"]
    assert np.all(ph == generate.RANDOM_PHASE) == (r in random_rows)


def test_resume_skips_the_finished_shard(built):
  root, info = built
  assert info["run1"]["run"]["written"] == ["shard_00000.npz"]
  assert not info["run1"]["complete"]
  assert info["run2"]["run"]["skipped"] == ["shard_00000.npz"]
  assert info["run2"]["run"]["written"] == ["shard_00001.npz"]
  assert info["run2"]["complete"] and info["run2"]["num_steps"] == 4 * T
  assert info["shard0_before"] == info["shard0_after"]       # not rewritten
  m = shards.read_manifest(str(root / "resumed"))
  assert [r["steps"] for r in shards.finished_shards(m)] == [2 * T, 2 * T]
  assert m["config"] == TINY.to_dict() and len(m["runs"]) == 2
  for rec in shards.finished_shards(m):
    assert rec["sha256"] == shards.sha256_file(str(root / "resumed" / rec["name"]))
  # Interrupted + resumed == generated in one go.
  a = reader.Dataset(str(root / "resumed"), fields=tuple(shards.STEP_FIELDS) + ("check_rgb",))
  b = reader.Dataset(str(root / "fresh"), fields=tuple(shards.STEP_FIELDS) + ("check_rgb",))
  for k in a.steps:
    np.testing.assert_array_equal(a.steps[k], b.steps[k], err_msg=k)
  for k in a.episodes:
    np.testing.assert_array_equal(a.episodes[k], b.episodes[k], err_msg=k)
  assert (root / "resumed" / "coverage.png").stat().st_size > 10000
  assert info["run2"]["coverage"]["steps"] == 4 * T
  assert (root / "resumed" / "preview.png").exists()


def test_corrupted_shard_is_detected_and_regenerated(built, tmp_path):
  root, info = built
  bad = tmp_path / "bad"
  shutil.copytree(root / "fresh", bad)
  p = bad / "shard_00001.npz"
  raw = p.read_bytes()
  p.write_bytes(raw[:len(raw) - 7])
  with pytest.raises(shards.CorruptShardError, match=r"shard_00001\.npz.*truncated"):
    reader.Dataset(str(bad))
  p.write_bytes(raw[:-1] + bytes([raw[-1] ^ 1]))
  with pytest.raises(shards.CorruptShardError, match=r"shard_00001\.npz.*sha256"):
    reader.Dataset(str(bad))
  # generate() on a damaged directory names the shard and generates it again.
  rep = info["repair"]
  assert list(rep["repaired"]) == ["shard_00001.npz"] and "truncated" in rep["repaired"][
      "shard_00001.npz"]
  assert rep["skipped"] == ["shard_00000.npz"] and rep["written"] == ["shard_00001.npz"]
  assert any("shard_00001.npz" in line for line in rep["log"])
  a = reader.Dataset(str(root / "repaired"))
  b = reader.Dataset(str(root / "fresh"))
  np.testing.assert_array_equal(a.steps["qpos"], b.steps["qpos"])


def test_config_change_refused(built):
  root, _ = built
  with pytest.raises(ValueError, match="noise"):
    generate.generate(str(root / "fresh"), dataclasses.replace(TINY, noise=0.3), **RUN)


def test_pairs_stay_inside_one_episode(checked):
  ds = checked
  src = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=2, split="all",
                           pairs=True)
  seen_offsets = set()
  for _ in range(4):
    b = next(src)
    assert set(b) >= {"source", "target", "factors", "target_factors", "episode"}
    s_idx = b["episode"] * T + b["source_step"]
    t_idx = b["episode"] * T + b["target_step"]
    # The frames really are the stated steps of that one episode, seen by one camera.
    np.testing.assert_array_equal(np.asarray(b["source"]), _images_at(ds, s_idx, b["camera"]))
    np.testing.assert_array_equal(np.asarray(b["target"]), _images_at(ds, t_idx, b["camera"]))
    np.testing.assert_array_equal(ds.steps["episode"][s_idx], ds.steps["episode"][t_idx])
    np.testing.assert_array_equal(np.asarray(b["target_factors"]), ds.factors(t_idx))
    seen_offsets.update((b["target_step"] - b["source_step"]).tolist())
  assert len(seen_offsets) > 4
  near = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=2, split="all",
                            pairs=True, max_offset=2)
  b = next(near)
  assert np.all(np.abs(b["target_step"] - b["source_step"]) <= 2)
  np.testing.assert_array_equal(b["target_episode"], b["episode"])


def test_pairs_across_episodes(checked):
  ds = checked
  src = reader.FrameSource(ds, batch_size=16, cameras=CAMS, image_size=SIZE, seed=3, split="all",
                           pairs=True, pair_episodes="any")
  crossed = 0
  for _ in range(2):
    b = next(src)
    t_idx = b["target_episode"] * T + b["target_step"]
    np.testing.assert_array_equal(np.asarray(b["target"]), _images_at(ds, t_idx, b["camera"]))
    np.testing.assert_array_equal(np.asarray(b["target_factors"]), ds.factors(t_idx))
    crossed += int(np.sum(b["target_episode"] != b["episode"]))
  assert crossed > 8                       # 4 episodes: about 3 in 4 pairs cross
  with pytest.raises(ValueError, match="pair_episodes"):
    reader.FrameSource(ds, batch_size=8, pairs=True, pair_episodes="other")
  with pytest.raises(ValueError, match="max_offset"):
    reader.FrameSource(ds, batch_size=8, pairs=True, pair_episodes="any", max_offset=2)


def test_epochs_shuffle_every_step_once_and_seed_determines(checked):
  ds = checked
  a = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=5, split="all")
  b = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=5, split="all")
  c = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=6, split="all")
  seen, order_c = [], []
  for _ in range(ds.num_steps // 8):                         # one epoch
    x, y, z = next(a), next(b), next(c)
    for k in ("episode", "step", "camera"):
      np.testing.assert_array_equal(x[k], y[k])
    np.testing.assert_array_equal(np.asarray(x["images"]), np.asarray(y["images"]))
    seen.extend((x["episode"] * T + x["step"]).tolist())
    order_c.extend((z["episode"] * T + z["step"]).tolist())
  assert sorted(seen) == list(range(ds.num_steps))
  assert seen != list(range(ds.num_steps)) and seen != order_c


def test_segmentation_and_object_centres(checked):
  ds = checked
  src = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=7, split="all")
  n_checked = 0
  for _ in range(3):
    b = next(src)
    seg = np.asarray(b["segmentation"])
    assert seg.shape == (8, SIZE, SIZE) and seg.min() >= 0 and seg.max() < len(
        states.SEGMENT_NAMES)
    assert np.all((seg == 0).any((1, 2))) and (seg == 4).any()   # background, robot
    rgb = np.asarray(b["images"]).astype(np.float64)
    green, yellow, blue = (rgb[seg == k].mean(0) for k in (1, 2, 3))  # labels match colours
    assert green[1] > max(green[0], green[2]) and blue[2] > max(blue[0], blue[1])
    assert min(yellow[0], yellow[1]) > yellow[2]
    centres = np.asarray(b["object_centres"])
    visible = np.asarray(b["object_visible"])
    for i in range(8):
      for k in range(3):
        mask = seg[i] == k + 1
        assert visible[i, k] == mask.any()
        if mask.sum() >= 4:                                  # the centre lies on the cube's pixels
          rows, cols = np.nonzero(mask)
          x, y = centres[i, k]
          assert cols.min() - 1 <= x <= cols.max() + 2 and rows.min() - 1 <= y <= rows.max() + 2
          n_checked += 1
  assert n_checked > 10


def test_representation_source_hook(built):
  root, _ = built
  from repmatters.representations import sources  # pylint: disable=g-import-not-at-top
  src = sources.make_source(str(root / "fresh"), image_size=SIZE, batch_size=8, pairs=False,
                            seed=0, camera="front_left", split="train")
  b = next(src)
  assert b["images"].shape == (8, SIZE, SIZE, 3) and b["factors"].shape == (8, 29)
  assert list(src.factor_names) == list(states.FACTOR_NAMES) and np.all(b["camera"] == 0)
  p = next(sources.make_source(str(root / "fresh"), image_size=SIZE, batch_size=8, pairs=True,
                               seed=0, camera="front_left", split="eval"))
  assert p["source"].shape == p["target"].shape == (8, SIZE, SIZE, 3) and len(p["factors"]) == 8


def test_behaviours_reach_and_drop(built):
  root, _ = built
  ds = reader.Dataset(str(root / "behaviours"))
  grasp = list(states.REWARD_NAMES).index("grasp")
  assert list(ds.episodes["ep_mode"]) == [generate.REACH, generate.DROP]
  # reach: approaches the (non-green) role-0 cube, stops there and holds, never grasps.
  e = ds.episode(0)
  cube = ds.episodes["ep_perm"][0, 0]
  hold = np.nonzero(e["phase"] == generate.HOLD_PHASE)[0]
  assert len(hold) > 50 and np.all(e["phase"][hold[0]:] == generate.HOLD_PHASE)
  dist = np.linalg.norm(e["tcp_pos"] - e["cube_pos"][:, cube], axis=-1)
  assert dist[hold[0]] < 0.01 and dist[hold[0]:].max() < 0.02
  assert np.linalg.norm(e["tcp_pos"][-1] - e["cube_pos"][-1, 0]) > 0.04    # not at green
  assert e["rewards"][:, grasp].max() == 0
  # drop: grasps and lifts the role-0 cube, opens mid-carry: the grasp ends and the cube falls.
  e = ds.episode(1)
  cube = ds.episodes["ep_perm"][1, 0]
  z = e["cube_pos"][:, cube, 2] - scene.CUBE_REST_Z
  drop = np.nonzero(e["phase"] == generate.DROP_PHASE)[0]
  assert len(drop) == generate.DROP_STEPS and np.all(np.diff(drop) == 1)
  assert e["rewards"][drop[0] - 1, grasp] == 1 and z[drop[0]] > 0.015
  after = slice(drop[0], drop[-1] + 6)
  assert e["rewards"][after, grasp].min() == 0 and z[after].min() < 0.005
  assert e["gripper"][after].max() > e["gripper"][drop[0]] + 0.005
  # ... and the expert recovers afterwards (RECOVER, then a new approach).
  assert (e["phase"][drop[-1]:] == expert.RECOVER).any()


def test_warp_impl_generates_the_same_episodes(built, tmp_path):
  pytest.importorskip("warp")
  root, _ = built
  cfg = dataclasses.replace(TINY, num_episodes=2, episode_length=4, check_cameras=())
  res = generate.generate(str(tmp_path / "warp"), cfg, num_envs=2, impl="warp", chunk=2,
                          progress=False)
  assert res["manifest"]["shards"]["shard_00000.npz"]["impl"] == "warp"
  w = reader.Dataset(str(tmp_path / "warp"))
  j = reader.Dataset(str(root / "fresh"))
  assert w.num_steps == 8 and np.all(np.isfinite(w.steps["qpos"]))
  # Episode e's reset depends on (seed, e) only: same arm pose and cube layout as with impl=jax.
  for r in range(2):
    np.testing.assert_allclose(w.episode(r)["qpos"][0], j.episode(r)["qpos"][0], atol=2e-3)
    np.testing.assert_allclose(w.episode(r)["tcp_pos"], j.episode(r)["tcp_pos"][:4], atol=3e-3)


def test_independent_scenes_render_their_factors(built):
  """Composed scenes (robot of one step, each cube of another): the factors a FrameSource gives
  are those of the rendered qpos, recomputed by kinematics."""
  root, _ = built
  ds = reader.Dataset(str(root / "behaviours"))
  src = reader.FrameSource(ds, batch_size=8, cameras=CAMS, image_size=SIZE, seed=4, split="all",
                           factor_sampling="independent")
  b = next(src)
  assert b["images"].shape == (8, SIZE, SIZE, 3) and b["factors"].shape == (8, 29)
  assert "rewards" not in b       # the stored rewards belong to the robot's step, not the scene
  qpos, factors, sources = independent.compose(ds, ds.valid_steps(ds.split_rows("all")), 16,
                                                np.random.default_rng(0))
  assert (sources[:, 1:] != sources[:, :1]).any()
  view = states.SceneView()
  d = jax.vmap(view.kinematics)(jax.numpy.asarray(qpos))
  recomputed = states.factor_vector_np(jax.device_get(jax.vmap(view.factors)(d)))
  np.testing.assert_allclose(recomputed, factors, atol=1e-3)
  with pytest.raises(ValueError, match="trajectories"):
    reader.FrameSource(ds, batch_size=8, pairs=True, factor_sampling="independent")
  with pytest.raises(ValueError, match="factor_sampling"):
    reader.FrameSource(ds, batch_size=8, factor_sampling="shuffled")
