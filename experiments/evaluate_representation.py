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
"""

import json
import os

import repmatters  # noqa: F401  (XLA flags before jax)

from absl import app
from absl import flags
from absl import logging
import jax
import numpy as np

from repmatters.data import states
from repmatters.representations import metrics
from repmatters.representations import sources
from repmatters.representations import train
from repmatters.representations import transporter

_WORKDIR = flags.DEFINE_string("workdir", None, "Training workdir.", required=True)
_SIZE = flags.DEFINE_enum("size", None, ["small", "medium", "full"], "Size (default: trained).")
_DATASET_DIR = flags.DEFINE_string("dataset_dir", None, "Dataset (default: the training one).")
_CAMERA = flags.DEFINE_string("camera", None, "Camera (default: the training one).")
_NUM_FRAMES = flags.DEFINE_integer("num_frames", 2048, "Held-out frames.")
_BATCH_SIZE = flags.DEFINE_integer("batch_size", 64, "Evaluation batch size.")
_SEED = flags.DEFINE_integer("seed", 0, "Seed of the held-out split.")
_OUTPUT = flags.DEFINE_string("output", "", "JSON path.")
_THRESHOLD = flags.DEFINE_float("threshold_px", 2.0, "Keypoint distance threshold.")
_KEYPOINT_IMAGE_SIZE = flags.DEFINE_integer("keypoint_image_size", 0,
                                            "Express keypoint distances at this image size.")


def _batches(source, num):
  n = 0
  while n < num:
    b = next(source)
    n += len(b["factors"])
    yield b


def evaluate(rep, params, single, pairs, num_frames, threshold, keypoint_size=0):
  """Metrics dict of rep on `num_frames` frames of the sources."""
  codes, factors, mse, ari, dists, visible = [], [], [], [], [], []
  rng = jax.random.PRNGKey(0)
  for b in _batches(single, num_frames):
    codes.append(np.asarray(rep.encode_full(params, b["images"])))
    factors.append(np.asarray(b["factors"]))
    if rep.name == "monet" or (rep.trainable and not rep.paired):
      out = jax.device_get(rep.outputs(params, train.device_batch(b), rng))
      mse.append(float(np.mean((out["reconstruction"] - out["images"]) ** 2)))
      if rep.name == "monet" and "segmentation" in b:
        ari.append(metrics.foreground_ari(b["segmentation"], out["segmentation"]))
    if rep.name == "transporter" and "object_centres" in b:
      size = b["images"].shape[1]
      kp = np.asarray(transporter.keypoints_to_pixels(codes[-1], size, rep.config["feature_size"]))
      scale = (keypoint_size / size) if keypoint_size else 1.0
      dists.append(metrics.keypoint_distances(kp * scale, np.asarray(b["object_centres"]) * scale))
      visible.append(np.asarray(b.get("object_visible", np.ones(dists[-1].shape, bool))))
  if rep.paired:
    for b in _batches(pairs, num_frames // 4):
      out = jax.device_get(rep.outputs(params, train.device_batch(b), rng))
      mse.append(float(np.mean((out["reconstruction"] - out["images"]) ** 2)))
  codes = np.concatenate(codes)
  raw_factors = np.concatenate(factors)
  # Metrics use the factors an image determines (cube yaws modulo their symmetry instead of
  # quaternion components); MIG over the 29 raw factors is kept as mig_<tag>_raw.
  factors, names = states.identifiable_factors(raw_factors, single.factor_names)
  result = {"model": rep.name, "size": rep.size, "frames": int(len(codes)),
            "factor_names": list(names), "raw_factor_names": list(single.factor_names)}
  if mse:
    result["reconstruction_mse"] = float(np.mean(mse))
  if ari:
    a = np.concatenate(ari)
    result["fg_ari"] = float(np.nanmean(a))
    result["fg_ari_images"] = int(np.sum(~np.isnan(a)))
  if dists:
    d = np.concatenate(dists)
    v = np.concatenate(visible)
    object_names = list(getattr(single, "object_names", [])) or None
    if object_names is None or len(object_names) != d.shape[1]:
      object_names = [str(i) for i in range(d.shape[1])]
    result["keypoints"] = metrics.keypoint_summary(d, v, threshold, object_names)
  for tag, idx in (("full", None), ("selected", rep.selection)):
    if tag == "selected" and idx is None:
      continue
    c = codes if idx is None else codes[:, list(idx)]
    m = metrics.mig(c, factors)
    dc = metrics.dci(c, factors)
    result[f"mig_{tag}"] = m["mig"]
    result[f"mig_{tag}_raw"] = metrics.mig(c, raw_factors)["mig"]
    result[f"mig_per_factor_{tag}"] = np.asarray(m["mig_per_factor"]).tolist()
    for k in ("disentanglement", "completeness", "informativeness"):
      result[f"dci_{k}_{tag}"] = dc[k]
  if rep.selection is not None:
    result["selection"] = list(rep.selection)
    result["selected_names"] = list(rep.selected_names)
  return result


def table(result):
  rows = [(k, v) for k, v in result.items() if isinstance(v, (int, float, str))]
  if "keypoints" in result:
    rows += [(f"keypoints/{k}", v) for k, v in result["keypoints"].items()]
  width = max(len(k) for k, _ in rows)
  return "\n".join(f"{k:<{width}}  {v:.4f}" if isinstance(v, float) else f"{k:<{width}}  {v}"
                   for k, v in rows)


def main(argv):
  del argv
  logging.set_verbosity(logging.WARNING)
  rep, params = train.load_representation(_WORKDIR.value, _SIZE.value)
  ckpt = train.Checkpointer(train.checkpoint_dir(_WORKDIR.value))
  meta = ckpt.restore_meta()
  ckpt.close()
  dataset_dir = meta["data"]["dataset_dir"] if _DATASET_DIR.value is None else _DATASET_DIR.value
  camera = _CAMERA.value or meta["data"]["camera"]
  kw = dict(image_size=rep.image_size, batch_size=_BATCH_SIZE.value, seed=_SEED.value,
            camera=camera, split="test")
  single = sources.make_source(dataset_dir, pairs=False, **kw)
  pairs = sources.make_source(dataset_dir, pairs=True, **kw) if rep.paired else None
  result = evaluate(rep, params, single, pairs, _NUM_FRAMES.value, _THRESHOLD.value,
                    _KEYPOINT_IMAGE_SIZE.value)
  result["workdir"] = os.path.abspath(_WORKDIR.value)
  result["dataset_dir"] = dataset_dir
  output = _OUTPUT.value or os.path.join(_WORKDIR.value, f"eval_{rep.size}.json")
  with open(output, "w") as f:
    json.dump(result, f, indent=1)
  print(table(result))
  print(f"written {output}")


if __name__ == "__main__":
  app.run(main)
