"""Held-out evaluation of a representation: reconstruction, MONet ARI, Transporter keypoints,
MIG / DCI (used by experiments/evaluate_representation.py and, periodically, by
experiments/train_representation.py --eval_every_s).
"""

from typing import Dict

import jax
import numpy as np

from repmatters.representations import metrics
from repmatters.representations import train
from repmatters.representations import transporter


# Issue 5's keypoint bar: some keypoint within this many pixels (at 64 x 64) of a cube's centre.
KEYPOINT_THRESHOLD_PX = 2.0


def _identifiable(factors, names):
  """data.states.identifiable_factors (imported here: the dataset side pulls in MuJoCo)."""
  from repmatters.data import states  # pylint: disable=g-import-not-at-top
  return states.identifiable_factors(factors, names)


def _batches(source, num):
  n = 0
  while n < num:
    b = next(source)
    n += len(b["factors"])
    yield b


def _disentanglement(rep, codes, factors, raw_factors, suffix=""):
  """MIG (identifiable `factors` and `raw_factors`) and DCI of the full and the selected
  embedding."""
  result = {}
  for tag, idx in (("full", None), ("selected", rep.selection)):
    if tag == "selected" and idx is None:
      continue
    c = codes if idx is None else codes[:, list(idx)]
    m = metrics.mig(c, factors)
    dc = metrics.dci(c, factors)
    result[f"mig_{tag}{suffix}"] = m["mig"]
    result[f"mig_{tag}_raw{suffix}"] = metrics.mig(c, raw_factors)["mig"]
    result[f"mig_per_factor_{tag}{suffix}"] = np.asarray(m["mig_per_factor"]).tolist()
    for k in ("disentanglement", "completeness", "informativeness"):
      result[f"dci_{k}_{tag}{suffix}"] = dc[k]
  return result


def evaluate(rep, params, single, pairs, num_frames, threshold, keypoint_size=0,
             independent=None, independent_frames=None):
  """Metrics dict of rep on `num_frames` frames of the sources.

  `independent` (optional): a source of scenes with independently drawn factors
  (`factor_sampling="independent"`); MIG / DCI on `independent_frames` (default `num_frames`)
  of them get the suffix '_independent'.
  """
  codes, factors, mse, ari, dists, visible = [], [], [], [], [], []
  centroid_dists, centroid_visible, reference_dists = [], [], []
  rng = jax.random.PRNGKey(0)
  for b in _batches(single, num_frames):
    codes.append(np.asarray(rep.encode_full(params, b["images"])))
    factors.append(np.asarray(b["factors"]))
    if rep.name == "monet" or (rep.trainable and not rep.paired):
      out = jax.device_get(rep.outputs(params, train.device_batch(b), rng))
      if "reconstruction" in out:  # (a registered model may have no decoder)
        mse.append(float(np.mean((out["reconstruction"] - out["images"]) ** 2)))
      if rep.name == "monet" and "segmentation" in b:
        ari.append(metrics.foreground_ari(b["segmentation"], out["segmentation"]))
    if rep.name == "transporter" and "object_centres" in b:
      size = b["images"].shape[1]
      kp = np.asarray(transporter.keypoints_to_pixels(codes[-1], size, rep.config["feature_size"]))
      scale = (keypoint_size / size) if keypoint_size else 1.0
      dists.append(metrics.keypoint_distances(kp * scale, np.asarray(b["object_centres"]) * scale))
      visible.append(np.asarray(b.get("object_visible", np.ones(dists[-1].shape, bool))))
      if "segmentation" in b:  # diagnostic: distance to the centroid of the cube's pixels
        labels = range(1, dists[-1].shape[1] + 1)  # data.states.SEGMENT_NAMES: cubes 1..N
        centres, seen = metrics.mask_centroids(np.asarray(b["segmentation"]), labels)
        centroid_dists.append(metrics.keypoint_distances(kp * scale, centres * scale))
        centroid_visible.append(seen)
        # Reference: the visible pixels' centroid itself as the keypoint (how far perspective
        # and occlusion put a cube's image from its projected centre).
        reference_dists.append(np.linalg.norm(
            (centres - np.asarray(b["object_centres"])) * scale, axis=-1))
  if rep.paired:
    for b in _batches(pairs, num_frames // 4):
      out = jax.device_get(rep.outputs(params, train.device_batch(b), rng))
      if "reconstruction" in out:  # (a registered model may have no decoder)
        mse.append(float(np.mean((out["reconstruction"] - out["images"]) ** 2)))
  codes = np.concatenate(codes)
  raw_factors = np.concatenate(factors)
  # Metrics use the factors an image determines (cube yaws modulo their symmetry instead of
  # quaternion components); MIG over the 29 raw factors is kept as mig_<tag>_raw.
  factors, names = _identifiable(raw_factors, single.factor_names)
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
    if centroid_dists:
      extra = metrics.keypoint_summary(np.concatenate(centroid_dists),
                                       np.concatenate(centroid_visible), threshold,
                                       [n + "_centroid" for n in object_names])
      for k, val in extra.items():
        if k != "threshold_px":
          result["keypoints"][k if "_centroid" in k else "centroid_" + k] = val
      reference = metrics.keypoint_summary(np.concatenate(reference_dists),
                                           np.concatenate(centroid_visible), threshold,
                                           object_names)
      for k, val in reference.items():
        if k != "threshold_px":
          result["keypoints"]["reference_centroid_" + k] = val
  result.update(_disentanglement(rep, codes, factors, raw_factors))
  if independent is not None:
    ind_codes, ind_raw = [], []
    for b in _batches(independent, independent_frames or num_frames):
      ind_codes.append(np.asarray(rep.encode_full(params, b["images"])))
      ind_raw.append(np.asarray(b["factors"]))
    ind_codes, ind_raw = np.concatenate(ind_codes), np.concatenate(ind_raw)
    result["independent_frames"] = int(len(ind_codes))
    result.update(_disentanglement(rep, ind_codes,
                                   _identifiable(ind_raw, independent.factor_names)[0], ind_raw,
                                   suffix="_independent"))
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


def scalars(result: Dict[str, object]) -> Dict[str, float]:
  """The scalar figures of an evaluate() result, keypoint summary flattened as keypoints/<k>."""
  out = {k: float(v) for k, v in result.items()
         if isinstance(v, (int, float)) and not isinstance(v, bool) and k != "frames"}
  for k, v in result.get("keypoints", {}).items():
    if isinstance(v, (int, float)):
      out[f"keypoints/{k}"] = float(v)
  return out
