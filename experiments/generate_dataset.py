"""Generate the representation dataset: batched expert rollouts, stored as states, resumable.

  python experiments/generate_dataset.py --out_dir=runs/dataset                 # 1,700 x 600 steps
  python experiments/generate_dataset.py --out_dir=runs/dataset_paper --num_episodes=52150
  python experiments/generate_dataset.py --out_dir=/tmp/tiny --num_episodes=4 --num_envs=2 \
      --episode_length=20 --shard_episodes=2 --impl=jax                       # CPU smoke test

Re-running on the same --out_dir verifies the finished shards (sha256), skips them and generates
the rest. Prints the generation rate in env-steps/s (overall, and after the first wave, i.e.
without compilation), writes the coverage summary PNG and a preview of rendered frames.
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

import json
import os

from absl import app, flags
import jax
import numpy as np
from PIL import Image

from repmatters import data
from repmatters.data import coverage, reader
from repmatters.sim import scene

_OUT_DIR = flags.DEFINE_string("out_dir", None, "dataset directory (resumed if it exists)",
                               required=True)
_NUM_EPISODES = flags.DEFINE_integer("num_episodes", 1700, "episodes in all")
_NUM_ENVS = flags.DEFINE_integer("num_envs", 1024, "episodes simulated in parallel")
_NOISE = flags.DEFINE_float("noise", 0.1, "mean Gaussian action-noise std of expert episodes")
_SEED = flags.DEFINE_integer("seed", 0, "dataset seed (episode e uses (seed, e))")
_IMAGE_SIZE = flags.DEFINE_integer("image_size", 64,
                                   "default render size recorded for readers; preview size")
_IMPL = flags.DEFINE_enum("impl", "auto", ["auto", "jax", "warp"], "MJX implementation")
_LENGTH = flags.DEFINE_integer("episode_length", 600, "steps per episode")
_SHARD = flags.DEFINE_integer("shard_episodes", 100, "episodes per shard file")
_DOMAINS = flags.DEFINE_list("domains", list(data.generate.ALL_DOMAINS), "experts, cycled")
_RANDOM = flags.DEFINE_float("random_fraction", 0.1, "fraction of random-action episodes")
_SWAP = flags.DEFINE_float("swap_fraction", 1.0, "fraction of expert episodes with permuted cubes")
_WEIGHTS = flags.DEFINE_list("mode_weights", ["0.55", "0.15", "0.15", "0.15"],
                             "relative weights of the full, reach, grasp, drop behaviours")
_CHUNK = flags.DEFINE_integer("chunk", 50, "steps per jitted scan")
_MAX_SHARDS = flags.DEFINE_integer("max_shards", 0, "stop after this many new shards (0: all)")
_COVERAGE = flags.DEFINE_string("coverage_png", "coverage.png",
                                "coverage PNG, relative to --out_dir ('' to skip)")
_PREVIEW = flags.DEFINE_integer("preview_frames", 6,
                                "frames per camera in OUT_DIR/preview.png (0 to skip)")
_CHECK_CAMERAS = flags.DEFINE_list("check_cameras", [],
                                   "also store frames of these cameras rendered while generating")
_CHECK_SIZE = flags.DEFINE_integer("check_size", 16, "size of the check frames")
_JSON = flags.DEFINE_string("json_out", "", "write the run summary as JSON here")
_PROGRESS = flags.DEFINE_bool("progress", True, "tqdm progress bar")


def write_preview(out_dir: str, frames: int, size: int) -> str:
  """A grid of `frames` random stored states (rows) seen by every camera (columns)."""
  ds = reader.Dataset(out_dir, fields=("qpos",), verify=False)
  idx = np.random.default_rng(0).choice(ds.valid_steps(np.arange(ds.num_episodes)), frames)
  cams = scene.CAMERA_NAMES
  render = reader.render_fn(cams, size, size)
  cols = [np.asarray(jax.device_get(render(ds.steps["qpos"][idx],
                                           np.full(frames, c, np.int32)))["images"])
          for c in range(len(cams))]                                   # C x [N, H, W, 3]
  grid = np.concatenate([np.concatenate(list(col), 0) for col in cols], 1)
  path = os.path.join(out_dir, "preview.png")
  Image.fromarray(grid).save(path)
  return path


def main(_):
  cfg = data.GenerateConfig(
      num_episodes=_NUM_EPISODES.value, episode_length=_LENGTH.value,
      shard_episodes=_SHARD.value, seed=_SEED.value, noise=_NOISE.value,
      domains=tuple(_DOMAINS.value), random_fraction=_RANDOM.value, swap_fraction=_SWAP.value,
      mode_weights=tuple(float(w) for w in _WEIGHTS.value),
      check_cameras=tuple(_CHECK_CAMERAS.value), check_size=_CHECK_SIZE.value)
  res = data.generate_dataset(_OUT_DIR.value, cfg, num_envs=_NUM_ENVS.value, impl=_IMPL.value,
                              chunk=_CHUNK.value, max_shards=_MAX_SHARDS.value or None,
                              image_size=_IMAGE_SIZE.value, progress=_PROGRESS.value)
  m = res["manifest"]
  run = m["runs"][-1]
  print("generated %d steps (%d shards, %d skipped as finished) in %.1f s on %s, impl=%s, "
        "%d envs: %.0f steps/s overall, %s steps/s after the first wave"
        % (res["steps"], len(res["written"]), len(res["skipped"]), res["wall_s"], run["device"],
           run["impl"], _NUM_ENVS.value, res["steps_per_s"],
           "%.0f" % res["steady_steps_per_s"] if np.isfinite(res["steady_steps_per_s"]) else "n/a"))
  summary = {"out_dir": _OUT_DIR.value, "complete": m["complete"], "num_steps": m["num_steps"],
             "run": run, "repaired": res["repaired"]}
  if m["shards"] and _COVERAGE.value:
    png = os.path.join(_OUT_DIR.value, _COVERAGE.value)
    summary["coverage"] = coverage.summarise(_OUT_DIR.value, png, verify=False)
    summary["coverage_png"] = png
    print("coverage:", json.dumps(summary["coverage"]))
  if m["shards"] and _PREVIEW.value:
    summary["preview_png"] = write_preview(_OUT_DIR.value, _PREVIEW.value, _IMAGE_SIZE.value)
  print(json.dumps({k: v for k, v in summary.items() if k != "coverage"}))
  if _JSON.value:
    os.makedirs(os.path.dirname(os.path.abspath(_JSON.value)), exist_ok=True)
    with open(_JSON.value, "w") as f:
      json.dump(summary, f, indent=1)


if __name__ == "__main__":
  app.run(main)
