"""The on-disk format: shards of whole episodes (.npz), a manifest JSON, sha256 checksums.

A dataset directory holds

  manifest.json        format, version, generating config, counts, field specs, one record per
                       finished shard {name, index, episodes [lo, hi), steps, bytes, sha256}
  shard_00000.npz      episodes [0, S), shard_00001.npz episodes [S, 2S), ... (uncompressed npz)
  coverage.png         coverage summary (repmatters.data.coverage)

Each shard stores, for E episodes of T steps, the step fields (leading axis E * T, episode-major)
and the episode fields (leading axis E) of `STEP_FIELDS` / `EPISODE_FIELDS`. Shards and the manifest
are written to a temporary name and renamed, so a crash leaves no half-written file under a final
name; a shard listed in the manifest whose size or checksum differs is reported by name
(`CorruptShardError`), never read silently.
"""

import hashlib
import io
import json
import os
import zipfile
import zlib
from typing import Any, Dict, Iterable, Mapping, Optional, Sequence

import numpy as np

FORMAT = "repmatters-dataset"
VERSION = 1
MANIFEST = "manifest.json"

# name -> (dtype, per-step shape); nq = 30 and nv = 27 for the basket cell.
STEP_FIELDS: Dict[str, tuple] = {
    "qpos": ("float32", (30,)),       # simulator state needed to reproduce the frame
    "qvel": ("float32", (27,)),
    "action": ("float32", (5,)),      # the action taken at this state, in [-1, 1]
    "rewards": ("float32", (8,)),     # all 8 task rewards of this state (states.REWARD_NAMES)
    "cube_pos": ("float32", (3, 3)),  # green, yellow, blue centre (m, world frame)
    "cube_quat": ("float32", (3, 4)),  # w x y z, w >= 0
    "tcp_pos": ("float32", (3,)),     # pinch point
    "tcp_quat": ("float32", (4,)),
    "gripper": ("float32", ()),       # opening in metres (0.085 open, 0 closed)
    "phase": ("int8", ()),            # generate.PHASE_NAMES
    "episode": ("int32", ()),         # global episode id
    "step": ("int32", ()),            # step index inside the episode
}
EPISODE_FIELDS: Dict[str, tuple] = {
    "ep_id": ("int32", ()),
    "ep_domain": ("int8", ()),        # index into generate.ALL_DOMAINS: which expert drove it
    "ep_mode": ("int8", ()),          # generate.MODES
    "ep_perm": ("int8", (3,)),        # expert's cube roles: role j (green, yellow, blue) -> cube
    "ep_noise": ("float32", ()),      # Gaussian action-noise std of the episode
    "ep_valid": ("int32", ()),        # leading steps with finite physics (T unless NaN)
}
CHECK_FIELD = "check_rgb"             # optional u8[E * T, C, h, w, 3], rendered while generating


class CorruptShardError(ValueError):
  """A shard is missing, truncated, fails its checksum or does not parse."""

  def __init__(self, shard: str, reason: str):
    super().__init__("dataset shard %s is corrupted: %s" % (shard, reason))
    self.shard = shard
    self.reason = reason


def shard_name(index: int) -> str:
  return "shard_%05d.npz" % index


def sha256_file(path: str, block: int = 1 << 22) -> str:
  h = hashlib.sha256()
  with open(path, "rb") as f:
    while True:
      b = f.read(block)
      if not b:
        return h.hexdigest()
      h.update(b)


def _atomic_write(path: str, data: bytes) -> None:
  tmp = path + ".tmp"
  with open(tmp, "wb") as f:
    f.write(data)
    f.flush()
    os.fsync(f.fileno())
  os.replace(tmp, path)


def write_shard(directory: str, index: int, arrays: Mapping[str, np.ndarray]) -> Dict[str, Any]:
  """Writes one shard atomically; returns its manifest record (without the episode range)."""
  buf = io.BytesIO()
  np.savez(buf, **{k: np.ascontiguousarray(v) for k, v in arrays.items()})
  data = buf.getvalue()
  name = shard_name(index)
  _atomic_write(os.path.join(directory, name), data)
  return {"name": name, "index": index, "steps": int(len(arrays["qpos"])),
          "bytes": len(data), "sha256": hashlib.sha256(data).hexdigest()}


def check_shard(directory: str, record: Mapping[str, Any], checksum: bool = True) -> None:
  """Raises CorruptShardError unless the shard's file matches its record (size, sha256)."""
  name = record["name"]
  path = os.path.join(directory, name)
  if not os.path.exists(path):
    raise CorruptShardError(name, "file missing (%s)" % path)
  size = os.path.getsize(path)
  if size != record["bytes"]:
    raise CorruptShardError(name, "truncated or resized: %d bytes on disk, manifest says %d"
                            % (size, record["bytes"]))
  if checksum:
    digest = sha256_file(path)
    if digest != record["sha256"]:
      raise CorruptShardError(name, "sha256 %s... does not match the manifest's %s..."
                              % (digest[:12], record["sha256"][:12]))


def load_shard(directory: str, record: Mapping[str, Any], fields: Optional[Iterable[str]] = None,
               checksum: bool = True) -> Dict[str, np.ndarray]:
  """Checks and reads a shard's arrays (all, or `fields`); every failure names the shard."""
  check_shard(directory, record, checksum)
  name = record["name"]
  try:
    with np.load(os.path.join(directory, name), allow_pickle=False) as z:
      keys = list(z.keys()) if fields is None else list(fields)
      missing = [k for k in keys if k not in z.files]
      if missing:
        raise CorruptShardError(name, "fields %s missing" % missing)
      out = {k: z[k] for k in keys}
  except CorruptShardError:
    raise
  except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, KeyError) as e:
    raise CorruptShardError(name, "unreadable (%s: %s)" % (type(e).__name__, e)) from e
  steps = record["steps"]
  for k, v in out.items():
    spec = STEP_FIELDS.get(k) or EPISODE_FIELDS.get(k)
    n = steps if (k in STEP_FIELDS or k == CHECK_FIELD) else record["episodes"][1] - record[
        "episodes"][0]
    if len(v) != n or (spec is not None and (v.dtype != np.dtype(spec[0])
                                             or v.shape[1:] != tuple(spec[1]))):
      raise CorruptShardError(name, "field %s has shape %s dtype %s, expected %d rows of %s"
                              % (k, v.shape, v.dtype, n, spec))
  return out


def read_manifest(directory: str) -> Dict[str, Any]:
  path = os.path.join(directory, MANIFEST)
  if not os.path.exists(path):
    raise FileNotFoundError("%s: no %s (not a repmatters dataset directory)"
                            % (directory, MANIFEST))
  with open(path) as f:
    try:
      m = json.load(f)
    except json.JSONDecodeError as e:
      raise ValueError("%s is not valid JSON: %s" % (path, e)) from e
  if m.get("format") != FORMAT or m.get("version") != VERSION:
    raise ValueError("%s: format %r version %r, expected %r version %d"
                     % (path, m.get("format"), m.get("version"), FORMAT, VERSION))
  return m


def write_manifest(directory: str, manifest: Mapping[str, Any]) -> None:
  _atomic_write(os.path.join(directory, MANIFEST),
                json.dumps(manifest, indent=1, sort_keys=False).encode())


def finished_shards(manifest: Mapping[str, Any]) -> Sequence[Dict[str, Any]]:
  """The manifest's shard records, in index order."""
  return sorted(manifest["shards"].values(), key=lambda r: r["index"])
