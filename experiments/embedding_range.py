"""Estimate a representation's per-dimension range over the dataset (for feature-control tasks).

  python experiments/embedding_range.py --model=monet --size=medium \
      --representation_dir=runs/reps/monet --dataset_dir=runs/dataset --image_size=64

Writes `<representation_dir>/range_<size>.json` (z_min, z_max, constant_dims), which
`representations.load` attaches as `rep.z_min` / `rep.z_max`; `train_agent.py
--aux_tasks=<model>` turns every varying dimension into a min and a max task. Dimensions that
never vary on the dataset are listed: they give no task.
"""

import repmatters  # noqa: F401  (sets XLA_FLAGS before jax is imported)

from absl import app, flags
from tqdm import tqdm

from repmatters import data, representations
from repmatters import quiet_logs

_MODEL = flags.DEFINE_string("model", None, "representation name", required=True)
_SIZE = flags.DEFINE_string("size", "full", "small | medium | full")
_REP_DIR = flags.DEFINE_string("representation_dir", None, "checkpoint dir (also the output dir)",
                               required=True)
_DATASET = flags.DEFINE_string("dataset_dir", None, "dataset directory", required=True)
_CAMERA = flags.DEFINE_string("camera", "front_left", "camera the agent embeds")
_IMAGE_SIZE = flags.DEFINE_integer("image_size", 64, "image size the agent renders")
_BATCHES = flags.DEFINE_integer("num_batches", 200, "batches of frames to scan")
_BATCH_SIZE = flags.DEFINE_integer("batch_size", 256, "frames per batch")
_SEED = flags.DEFINE_integer("seed", 0, "sampling seed")


def main(_):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  name = representations.canonical_name(_MODEL.value)
  size = representations.size_name(_SIZE.value)
  rep, params = representations._load_model(name, _REP_DIR.value, size, _IMAGE_SIZE.value)  # pylint: disable=protected-access
  source = data.representation_source(_DATASET.value, camera=_CAMERA.value,
                                      image_size=_IMAGE_SIZE.value, batch_size=_BATCH_SIZE.value,
                                      seed=_SEED.value, split="train")
  batches = (next(source) for _ in tqdm(range(_BATCHES.value), desc="embedding range"))
  z_min, z_max, n = representations.ranges.estimate_range(rep.encode, params, batches)
  path = representations.ranges.save_range(
      _REP_DIR.value, size, z_min, z_max,
      {"model": name, "size": size, "frames": n, "camera": _CAMERA.value,
       "image_size": _IMAGE_SIZE.value, "dataset_dir": _DATASET.value})
  const = representations.ranges.constant_dims(z_min, z_max)
  print("%s/%s: %d dims over %d frames -> %s" % (name, size, z_min.shape[0], n, path))
  if len(const):
    print("dims that never vary on the dataset (they give no task): %s" % const.tolist())


if __name__ == "__main__":
  app.run(main)
