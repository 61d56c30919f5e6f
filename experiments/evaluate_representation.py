r"""Evaluates a trained representation checkpoint on held-out frames.

  python experiments/evaluate_representation.py --workdir=/tmp/tp [--size=small]

Reports (JSON at --output, default <workdir>/eval_<size>.json, and a table):
  reconstruction MSE (images in [0, 1]; Transporter: target frame from a pair),
  MONet foreground ARI against the ground-truth segmentation,
  Transporter keypoint distance to each object's projected centre (pixels at
  --keypoint_image_size, default the model's) and the fraction within 2 px,
  MIG and DCI of the full embedding (and of the selected dims) against the
  ground-truth factors an image determines (data.states.identifiable_factors: cube
  and TCP yaws modulo their symmetry instead of quaternions; MIG over the 29 raw
  factors as mig_<tag>_raw). Data: --dataset_dir (default: the one trained on) split 'test'.
  The same MIG / DCI on --independent_frames scenes of the split whose factors are drawn
  independently (`data.independent`: the robot of one step, each cube from another; the
  disentanglement metrics assume independent factors, which trajectory frames lack), as
  mig_<tag>_independent etc.
"""

import json
import os

import repmatters  # noqa: F401  (XLA flags before jax)

from absl import app
from absl import flags
from absl import logging

from repmatters.representations import evaluation
from repmatters.representations import sources
from repmatters.representations import train

_WORKDIR = flags.DEFINE_string("workdir", None, "Training workdir.", required=True)
_SIZE = flags.DEFINE_enum("size", None, ["small", "medium", "full"], "Size (default: trained).")
_DATASET_DIR = flags.DEFINE_string("dataset_dir", None, "Dataset (default: the training one).")
_CAMERA = flags.DEFINE_string("camera", None, "Camera (default: the training one).")
_NUM_FRAMES = flags.DEFINE_integer("num_frames", 2048, "Held-out frames.")
_BATCH_SIZE = flags.DEFINE_integer("batch_size", 64, "Evaluation batch size.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the held-out split.")
_OUTPUT = flags.DEFINE_string("output", "", "JSON path.")
_THRESHOLD = flags.DEFINE_float("threshold_px", evaluation.KEYPOINT_THRESHOLD_PX,
                                "Keypoint distance threshold.")
_INDEPENDENT_FRAMES = flags.DEFINE_integer(
    "independent_frames", -1, "Scenes with independent factors for MIG / DCI (-1: --num_frames, "
    "0: none).")
_KEYPOINT_IMAGE_SIZE = flags.DEFINE_integer("keypoint_image_size", 0,
                                            "Express keypoint distances at this image size.")


def main(argv):
  del argv
  logging.set_verbosity(logging.WARNING)
  rep, params = train.load_representation(_WORKDIR.value, _SIZE.value)
  meta = train.load_meta(_WORKDIR.value)
  dataset_dir = meta["data"]["dataset_dir"] if _DATASET_DIR.value is None else _DATASET_DIR.value
  camera = _CAMERA.value or meta["data"]["camera"]
  kw = dict(image_size=rep.image_size, batch_size=_BATCH_SIZE.value, seed=_SEED.value,
            camera=camera, split="test")
  single = sources.make_source(dataset_dir, pairs=False, **kw)
  pairs = sources.make_source(dataset_dir, pairs=True, **kw) if rep.paired else None
  n_ind = _NUM_FRAMES.value if _INDEPENDENT_FRAMES.value < 0 else _INDEPENDENT_FRAMES.value
  n_ind = n_ind if dataset_dir else 0   # synthetic squares: their factors are independent already
  independent = (sources.make_source(dataset_dir, pairs=False, factor_sampling="independent",
                                     segmentation=False, **kw) if n_ind else None)
  result = evaluation.evaluate(rep, params, single, pairs, _NUM_FRAMES.value, _THRESHOLD.value,
                               _KEYPOINT_IMAGE_SIZE.value, independent=independent,
                               independent_frames=n_ind)
  result["workdir"] = os.path.abspath(_WORKDIR.value)
  result["dataset_dir"] = dataset_dir
  output = _OUTPUT.value or os.path.join(_WORKDIR.value, f"eval_{rep.size}.json")
  with open(output, "w") as f:
    json.dump(result, f, indent=1)
  print(evaluation.table(result))
  print(f"written {output}")


if __name__ == "__main__":
  app.run(main)
