"""Reading a dataset: verified shards in host memory, shuffled batches rendered on the device.

  ds = Dataset(dataset_dir)                      # checks every shard (size + sha256)
  src = FrameSource(ds, batch_size=64, cameras=("front_left",), image_size=64, seed=0)
  batch = next(src)                              # images u8[B, H, W, 3] (jax), factors f32[B, 29]

Frames are rendered from the stored qpos inside one jitted function (kinematics + ray caster,
vmapped over the batch), so any camera and any image size can be read from the same dataset.
Sampling is deterministic given the seed: an epoch is a permutation of the split's valid steps.
"""

import functools
import logging
import os
from typing import Any, Dict, Iterator, Optional, Sequence, Tuple

import jax
import numpy as np

from repmatters.data import independent
from repmatters.data import shards
from repmatters.data import states

SPLITS = ("train", "eval", "test", "all")
FACTOR_SAMPLING = ("trajectory", "independent")
PAIR_EPISODES = ("same", "any")
SPLIT_PERIOD = 20     # episode id % 20: 18 -> eval, 19 -> test, others -> train
FACTOR_FIELDS = ("cube_pos", "cube_quat", "tcp_pos", "tcp_quat", "gripper")
READ_FIELDS = ("qpos",) + FACTOR_FIELDS + ("rewards", "phase")


class Dataset:
  """The finished shards of a dataset directory, loaded into host memory.

  Attributes:
    manifest: the manifest dict.
    steps: step fields, each [S, ...] with S = num_episodes * T, episode-major.
    episodes: episode fields (`shards.EPISODE_FIELDS`), each [E, ...].
    episode_length: T; episode row r holds steps r * T .. r * T + T - 1.
  """

  def __init__(self, directory: str, fields: Sequence[str] = READ_FIELDS, verify: bool = True):
    """Loads `fields` (plus episode / step ids and the episode fields) of every finished shard.

    Raises shards.CorruptShardError (naming the shard) for a missing, truncated, unreadable or
    checksum-failing shard; `verify=False` skips the sha256 (sizes and parsing are still checked).
    """
    self.directory = directory
    self.manifest = shards.read_manifest(directory)
    records = shards.finished_shards(self.manifest)
    if not records:
      raise ValueError("%s has no finished shard yet" % directory)
    if not self.manifest["complete"]:
      logging.warning("%s is incomplete: reading its %d finished shards of %d", directory,
                      len(records), self.manifest["num_shards"])
    self.episode_length = t = int(self.manifest["episode_length"])
    want = tuple(dict.fromkeys(tuple(fields) + ("episode", "step") + tuple(shards.EPISODE_FIELDS)))
    parts = []
    for rec in records:
      a = shards.load_shard(directory, rec, want, checksum=verify)
      lo, hi = rec["episodes"]
      ok = (np.array_equal(a["ep_id"], np.arange(lo, hi))
            and np.array_equal(a["episode"], np.repeat(a["ep_id"], t))
            and np.array_equal(a["step"], np.tile(np.arange(t, dtype=np.int32), hi - lo)))
      if not ok:
        raise shards.CorruptShardError(rec["name"], "episode / step ids do not match episodes "
                                       "[%d, %d) of %d steps" % (lo, hi, t))
      parts.append(a)
    self.steps = {k: np.concatenate([p[k] for p in parts]) for k in want
                  if k not in shards.EPISODE_FIELDS}
    self.episodes = {k: np.concatenate([p[k] for p in parts]) for k in shards.EPISODE_FIELDS}
    self.factor_names = tuple(self.manifest["factor_names"])
    self.reward_names = tuple(self.manifest["reward_names"])

  @property
  def num_episodes(self) -> int:
    return len(self.episodes["ep_id"])

  @property
  def num_steps(self) -> int:
    return self.num_episodes * self.episode_length

  def factors(self, index: np.ndarray) -> np.ndarray:
    """f32[B, 29] factor vectors (FACTOR_NAMES order) of global step indices int[B]."""
    return states.factor_vector_np({k: self.steps[k][index] for k in FACTOR_FIELDS})

  def split_rows(self, split: str) -> np.ndarray:
    """Episode rows of a split (by episode id; every split is all episodes below 20 episodes)."""
    if split not in SPLITS:
      raise ValueError("split must be one of %s, got %r" % (SPLITS, split))
    ids = self.episodes["ep_id"]
    if split == "all" or self.num_episodes < SPLIT_PERIOD:
      if split != "all":
        logging.warning("%d episodes: too few for disjoint splits, %r reads all of them",
                        self.num_episodes, split)
      return np.arange(self.num_episodes)
    r = ids % SPLIT_PERIOD
    mask = {"eval": r == SPLIT_PERIOD - 2, "test": r == SPLIT_PERIOD - 1}.get(
        split, r < SPLIT_PERIOD - 2)
    return np.nonzero(mask)[0]

  def valid_steps(self, rows: np.ndarray) -> np.ndarray:
    """int64 global step indices of the finite-physics steps of episode rows."""
    t = self.episode_length
    valid = self.episodes["ep_valid"][rows]
    return np.concatenate([r * t + np.arange(v, dtype=np.int64) for r, v in zip(rows, valid)])

  def episode(self, row: int) -> Dict[str, np.ndarray]:
    """The loaded step fields of one episode row, each [T, ...]."""
    t = self.episode_length
    return {k: v[row * t:(row + 1) * t] for k, v in self.steps.items()}


@functools.lru_cache(maxsize=16)
def render_fn(cameras: Tuple[str, ...], height: int, width: int, shadows: bool = False):
  """Jitted f(qpos f32[B, nq], cam int32[B]) -> `states.SceneView.frame` dict, batched."""
  view = states.SceneView(states.camera_slots(cameras), height, width, shadows)
  return jax.jit(jax.vmap(view.frame))


@functools.lru_cache(maxsize=4)
def _cached_dataset(directory: str, mtime: float) -> Dataset:
  del mtime  # cache key: a rewritten manifest reloads
  return Dataset(directory)


def open_dataset(directory: str) -> Dataset:
  """A (cached per directory and manifest version) verified Dataset."""
  directory = os.path.abspath(directory)
  return _cached_dataset(directory, os.path.getmtime(os.path.join(directory, shards.MANIFEST)))


class FrameSource:
  """Infinite iterator of shuffled, device-ready batches (an `interface.BatchSource`).

  Single frames: {'images': u8[B, H, W, 3], 'factors': f32[B, 29], 'segmentation': i32[B, H, W]
  (if asked; states.SEGMENT_NAMES labels), 'object_centres': f32[B, 3, 2] (cube centres, pixels),
  'object_visible': bool[B, 3], 'camera': i32[B] (index into `cameras`), 'episode': i32[B],
  'step': i32[B], 'rewards': f32[B, 8]}.
  Pairs (`pairs=True`, Transporter): {'source', 'target': u8[B, H, W, 3], two frames of one
  episode seen by one camera; 'factors' (of source), 'target_factors', 'camera', 'episode',
  'source_step', 'target_step', 'target_episode'}.
  Each frame's camera is drawn uniformly from `cameras` (fixed when there is one).
  `factor_sampling="independent"` (single frames only) composes each frame from the robot of
  one step and each cube of another (`independent.compose`: factors drawn independently, for
  MIG / DCI); 'episode' and 'step' are then the robot's. `pair_episodes="any"` draws a pair's
  target from any episode of the split (the paper's appendix: source and target frames "sampled
  randomly from buffers ... extracted from different episodes"), so every object moves between
  the two frames; the default "same" keeps both in one episode.
  """

  object_names = states.CUBES

  def __init__(self, dataset: Dataset, *, batch_size: int, cameras: Sequence[str] = ("front_left",),
               image_size: Optional[int] = None, pairs: bool = False, seed: int = 0,
               split: str = "train", segmentation: bool = True, max_offset: Optional[int] = None,
               shadows: bool = False, factor_sampling: str = "trajectory",
               pair_episodes: str = "same"):
    if factor_sampling not in FACTOR_SAMPLING:
      raise ValueError("factor_sampling must be one of %s, got %r" % (FACTOR_SAMPLING,
                                                                      factor_sampling))
    if pairs and factor_sampling != "trajectory":
      raise ValueError("frame pairs come from trajectories (factor_sampling='trajectory')")
    if pair_episodes not in PAIR_EPISODES:
      raise ValueError("pair_episodes must be one of %s, got %r" % (PAIR_EPISODES, pair_episodes))
    if pair_episodes == "any" and max_offset is not None:
      raise ValueError("max_offset bounds pairs within one episode (pair_episodes='same')")
    self.factor_sampling = factor_sampling
    self.pair_episodes = pair_episodes
    self.dataset = dataset
    self.batch_size = int(batch_size)
    self.cameras = states.camera_slots(cameras)
    self.image_size = int(image_size or dataset.manifest["render"]["image_size"])
    self.pairs = pairs
    self.segmentation = segmentation
    self.max_offset = max_offset
    self.factor_names = dataset.factor_names
    self.reward_names = dataset.reward_names
    self._render = render_fn(self.cameras, self.image_size, self.image_size, shadows)
    self._rng = np.random.default_rng(seed)
    self._valid = dataset.valid_steps(dataset.split_rows(split))
    if not len(self._valid):
      raise ValueError("split %r of %s has no valid step" % (split, dataset.directory))
    self._order = np.zeros(0, np.int64)
    self._pos = 0
    self._next = None

  def _indices(self, n: int) -> np.ndarray:
    """The next n steps of the epoch's permutation (a new permutation at each epoch end)."""
    out = []
    while n > 0:
      if self._pos >= len(self._order):
        self._order = self._rng.permutation(self._valid)
        self._pos = 0
      take = self._order[self._pos:self._pos + n]
      self._pos += len(take)
      n -= len(take)
      out.append(take)
    return np.concatenate(out)

  def _targets(self, source: np.ndarray) -> np.ndarray:
    """A step of the same episode for each source step (within +-max_offset if set), or with
    pair_episodes='any' a step of any episode of the split."""
    if self.pair_episodes == "any":
      return self._rng.choice(self._valid, len(source))
    t = self.dataset.episode_length
    rows, steps = source // t, source % t
    valid = self.dataset.episodes["ep_valid"][rows].astype(np.int64)
    if self.max_offset is None:
      tgt = np.floor(self._rng.random(len(source)) * valid).astype(np.int64)
    else:
      off = self._rng.integers(-self.max_offset, self.max_offset + 1, len(source))
      tgt = np.clip(steps + off, 0, valid - 1)
    return rows * t + tgt

  def _frames(self, index: np.ndarray, cam: np.ndarray, qpos=None) -> Dict[str, jax.Array]:
    qpos = jax.device_put(self.dataset.steps["qpos"][index] if qpos is None else qpos)
    return self._render(qpos, jax.device_put(cam.astype(np.int32)))

  def _make(self) -> Dict[str, Any]:
    b = self.batch_size
    t = self.dataset.episode_length
    qpos = None
    if self.factor_sampling == "independent":
      qpos, factors, sources = independent.compose(self.dataset, self._valid, b, self._rng)
      index = sources[:, 0]
    else:
      index = self._indices(b)
      factors = self.dataset.factors(index)
    cam = self._rng.integers(0, len(self.cameras), b).astype(np.int32)
    out = {"camera": cam, "episode": self.dataset.episodes["ep_id"][index // t],
           "factors": jax.device_put(factors)}
    if self.pairs:
      target = self._targets(index)
      out["source"] = self._frames(index, cam)["images"]
      out["target"] = self._frames(target, cam)["images"]
      out["target_factors"] = jax.device_put(self.dataset.factors(target))
      out["source_step"] = (index % t).astype(np.int32)
      out["target_step"] = (target % t).astype(np.int32)
      out["target_episode"] = self.dataset.episodes["ep_id"][target // t]
      return out
    fr = self._frames(index, cam, qpos)
    out.update(images=fr["images"], object_centres=fr["object_centres"],
               object_visible=fr["object_visible"], step=(index % t).astype(np.int32))
    if self.segmentation:
      out["segmentation"] = fr["segmentation"]
    if "rewards" in self.dataset.steps and qpos is None:
      out["rewards"] = jax.device_put(self.dataset.steps["rewards"][index])
    return out

  def __iter__(self) -> Iterator[Dict[str, Any]]:
    return self

  def __next__(self) -> Dict[str, Any]:
    # One batch in flight: the next one is dispatched (rendered asynchronously) before returning.
    if self._next is None:
      self._next = self._make()
    out, self._next = self._next, self._make()
    return out


def representation_source(dataset_dir: str, *, camera: str = "front_left", image_size: int = 64,
                          batch_size: int = 64, pairs: bool = False, seed: int = 0,
                          split: str = "train", **kwargs) -> FrameSource:
  """The hook `representations.sources.make_source` calls: a FrameSource of one dataset.

  `camera`: a camera name, a comma-separated list (random per frame) or "random" (all cameras).
  """
  ds = open_dataset(dataset_dir)
  cams = tuple(ds.manifest["cameras"]) if camera == "random" else tuple(camera.split(","))
  return FrameSource(ds, batch_size=batch_size, cameras=cams, image_size=image_size, pairs=pairs,
                     seed=seed, split=split, **kwargs)
