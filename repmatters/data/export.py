"""Export rendered frames to plain arrays for use outside the project.

  export.export_images(dataset_dir, "frames.npz", camera="front_left", image_size=64,
                       num_frames=10000, seed=0)

writes `images` u8[N, H, W, 3], `factors` f32[N, 29] with `factor_names`, `rewards` f32[N, 8] with
`reward_names`, `episode` / `step` i32[N], `qpos` f32[N, nq], `object_centres` f32[N, 3, 2],
`object_visible` bool[N, 3] and optionally `segmentation` i32[N, H, W] (`segment_names`). A path
ending in .npz gives one uncompressed .npz (built in memory); any other path a directory of .npy
files written incrementally (memory-mapped: any N) plus `meta.json`.

  python -m repmatters.data.export --dataset_dir=DIR --out=frames.npz --num_frames=10000
"""

import json
import os
from typing import Any, Dict, Optional

import jax
import numpy as np

from repmatters.data import reader
from repmatters.data import states


def export_images(dataset_dir: str, path: str, *, camera: str = "front_left",
                  image_size: int = 64, num_frames: Optional[int] = None, seed: int = 0,
                  split: str = "all", segmentation: bool = False, batch_size: int = 256,
                  verify: bool = True) -> Dict[str, Any]:
  """Renders frames of `dataset_dir` and writes them to `path`; returns a summary dict.

  num_frames: None for every valid step of the split (in episode / step order), else that many
    distinct steps drawn with `seed` (kept in episode / step order).
  """
  ds = reader.Dataset(dataset_dir, verify=verify)
  index = ds.valid_steps(ds.split_rows(split))
  if num_frames is not None and num_frames < len(index):
    index = np.sort(np.random.default_rng(seed).choice(index, num_frames, replace=False))
  n = len(index)
  render = reader.render_fn((camera,), image_size, image_size)
  t = ds.episode_length
  meta = {"dataset_dir": os.path.abspath(dataset_dir), "camera": camera,
          "image_size": image_size, "split": split, "frames": n, "seed": seed,
          "factor_names": list(ds.factor_names), "reward_names": list(ds.reward_names),
          "segment_names": list(states.SEGMENT_NAMES)}
  shapes = {"images": ((n, image_size, image_size, 3), np.uint8),
            "factors": ((n, len(ds.factor_names)), np.float32),
            "rewards": ((n, len(ds.reward_names)), np.float32),
            "episode": ((n,), np.int32), "step": ((n,), np.int32),
            "qpos": ((n, ds.steps["qpos"].shape[1]), np.float32),
            "object_centres": ((n, len(states.CUBES), 2), np.float32),
            "object_visible": ((n, len(states.CUBES)), bool)}
  if segmentation:
    shapes["segmentation"] = ((n, image_size, image_size), np.int32)
  as_npz = path.endswith(".npz")
  if as_npz:
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    out = {k: np.zeros(s, d) for k, (s, d) in shapes.items()}
  else:
    os.makedirs(path, exist_ok=True)
    out = {k: np.lib.format.open_memmap(os.path.join(path, k + ".npy"), mode="w+", dtype=d,
                                        shape=s) for k, (s, d) in shapes.items()}
  for lo in range(0, n, batch_size):
    idx = index[lo:lo + batch_size]
    m = len(idx)
    padded = np.concatenate([idx, np.repeat(idx[-1:], batch_size - m)])   # one compiled shape
    fr = jax.device_get(render(ds.steps["qpos"][padded], np.zeros(batch_size, np.int32)))
    out["images"][lo:lo + m] = fr["images"][:m]
    out["object_centres"][lo:lo + m] = fr["object_centres"][:m]
    out["object_visible"][lo:lo + m] = fr["object_visible"][:m]
    if segmentation:
      out["segmentation"][lo:lo + m] = fr["segmentation"][:m]
  out["factors"][:] = ds.factors(index)
  out["rewards"][:] = ds.steps["rewards"][index]
  out["episode"][:] = ds.episodes["ep_id"][index // t]
  out["step"][:] = index % t
  out["qpos"][:] = ds.steps["qpos"][index]
  if as_npz:
    names = {k: np.asarray(meta[k]) for k in ("factor_names", "reward_names", "segment_names")}
    np.savez(path, **out, **names, camera=np.asarray(camera))
  else:
    for a in out.values():
      a.flush()
    with open(os.path.join(path, "meta.json"), "w") as f:
      json.dump(meta, f, indent=1)
  return dict(meta, path=path)


def main(argv):
  del argv
  from absl import flags  # pylint: disable=g-import-not-at-top
  f = flags.FLAGS
  summary = export_images(f.dataset_dir, f.out, camera=f.camera, image_size=f.image_size,
                          num_frames=f.num_frames or None, seed=f.seed, split=f.split,
                          segmentation=f.segmentation)
  print(json.dumps({k: v for k, v in summary.items() if not k.endswith("_names")}))


if __name__ == "__main__":
  from absl import app, flags  # pylint: disable=g-import-not-at-top
  flags.DEFINE_string("dataset_dir", None, "dataset directory", required=True)
  flags.DEFINE_string("out", None, ".npz file or output directory", required=True)
  flags.DEFINE_string("camera", "front_left", "camera name")
  flags.DEFINE_integer("image_size", 64, "image side")
  flags.DEFINE_integer("num_frames", 0, "random frames to export (0: all)")
  flags.DEFINE_integer("seed", 0, "frame sampling seed")
  flags.DEFINE_enum("split", "all", list(reader.SPLITS), "episode split")
  flags.DEFINE_bool("segmentation", False, "also export segmentation masks")
  app.run(main)
