"""Evaluation metrics of representations (numpy): ARI, MIG, DCI, keypoint distance.

- Adjusted Rand index (Hubert & Arabie) per image; foreground ARI ignores the
  pixels whose ground-truth label is background (as for MONet / IODINE).
- MIG (Chen et al. 2018, disentanglement_lib conventions): codes discretised by a
  20-bin equal-width histogram per dimension; continuous factors discretised the
  same way (factors with <= 20 distinct values are used as they are); per factor,
  the gap between the two largest mutual informations with a code, over the
  factor's entropy; averaged over non-constant factors.
- DCI (Eastwood & Williams 2018): importance matrix R[code, factor] from one
  regressor per factor. disentanglement_lib uses scikit-learn's gradient-boosted
  trees; scikit-learn is not available here, so `GradientBoostedTrees` is a small
  histogram gradient-boosted regression-tree ensemble in numpy (squared loss,
  depth 3, 100 trees, shrinkage 0.1, 32 quantile bins per code): a code's
  importance for a factor is its total squared-error reduction over all splits,
  normalised to sum to 1 per factor (sklearn's `feature_importances_` is the same
  quantity averaged per tree). Disentanglement and completeness are 1 minus the
  normalised entropies of R's rows / columns, weighted by row / column mass;
  informativeness is the held-out R^2 of the regressors (factors are continuous
  poses here, not classes; the squared error over the factor's variance on all
  frames), averaged over the factors that vary.
- Keypoint distance: for each object, the pixel distance of the nearest keypoint
  to its projected centre (the bar), and, as a diagnostic, to the centroid of its
  visible pixels (`mask_centroids`).
- `select_dimensions`: the Small / Medium subsets of disentangled models, by
  importance for the green and yellow cube factors.
"""

from typing import Dict, List, Optional, Sequence, Tuple

import numpy as np

NUM_BINS = 20


# ---------------------------------------------------------------- ARI


def _comb2(n):
  n = np.asarray(n, np.float64)
  return n * (n - 1.0) / 2.0


def adjusted_rand_index(labels_true: np.ndarray, labels_pred: np.ndarray) -> float:
  """ARI of two partitions of the same points (int arrays of any shape).

  Two single-cluster partitions (or fewer than 2 points) count as identical: 1.
  """
  a = np.asarray(labels_true).ravel()
  b = np.asarray(labels_pred).ravel()
  if a.shape != b.shape:
    raise ValueError(f"shapes differ: {a.shape} vs {b.shape}")
  n = a.size
  if n < 2:
    return 1.0
  _, ai = np.unique(a, return_inverse=True)
  _, bi = np.unique(b, return_inverse=True)
  table = np.bincount(ai * (bi.max() + 1) + bi, minlength=(ai.max() + 1) * (bi.max() + 1))
  table = table.reshape(ai.max() + 1, bi.max() + 1)
  sum_ij = _comb2(table).sum()
  sum_a = _comb2(table.sum(axis=1)).sum()
  sum_b = _comb2(table.sum(axis=0)).sum()
  expected = sum_a * sum_b / _comb2(n)
  max_index = 0.5 * (sum_a + sum_b)
  if max_index == expected:  # both partitions trivial (all one cluster or all singletons)
    return 1.0
  return float((sum_ij - expected) / (max_index - expected))


def foreground_ari(true_seg: np.ndarray, pred_seg: np.ndarray, background: int = 0) -> np.ndarray:
  """Per-image ARI over the non-background pixels. i32[B, H, W] x2 -> f64[B].

  Images with no foreground pixel give NaN (use np.nanmean).
  """
  true_seg = np.asarray(true_seg)
  pred_seg = np.asarray(pred_seg)
  out = np.full(true_seg.shape[0], np.nan)
  for i in range(true_seg.shape[0]):
    fg = true_seg[i] != background
    if fg.any():
      out[i] = adjusted_rand_index(true_seg[i][fg], pred_seg[i][fg])
  return out


# ---------------------------------------------------------------- MIG


def histogram_discretize(x: np.ndarray, num_bins: int = NUM_BINS) -> np.ndarray:
  """f[N, D] -> i[N, D]: per column, the index of its equal-width histogram bin."""
  x = np.asarray(x, np.float64)
  out = np.zeros(x.shape, np.int64)
  for d in range(x.shape[1]):
    edges = np.histogram(x[:, d], num_bins)[1]
    out[:, d] = np.digitize(x[:, d], edges[:-1])
  return out


def discretize_factors(factors: np.ndarray, num_bins: int = NUM_BINS) -> np.ndarray:
  """Factors with <= num_bins distinct values keep their classes; others are binned."""
  factors = np.asarray(factors)
  out = np.zeros(factors.shape, np.int64)
  for k in range(factors.shape[1]):
    values, inverse = np.unique(factors[:, k], return_inverse=True)
    if len(values) <= num_bins:
      out[:, k] = inverse
    else:
      out[:, k] = histogram_discretize(factors[:, k:k + 1], num_bins)[:, 0]
  return out


def discrete_entropy(x: np.ndarray) -> float:
  """Entropy (nats) of an int[N] sample."""
  _, counts = np.unique(x, return_counts=True)
  p = counts / counts.sum()
  return float(-np.sum(p * np.log(p)))


def discrete_mutual_info(x: np.ndarray, y: np.ndarray) -> float:
  """Mutual information (nats) of two int[N] samples (plug-in estimate)."""
  _, xi = np.unique(x, return_inverse=True)
  _, yi = np.unique(y, return_inverse=True)
  ny = yi.max() + 1
  joint = np.bincount(xi * ny + yi, minlength=(xi.max() + 1) * ny).reshape(-1, ny)
  pxy = joint / joint.sum()
  px = pxy.sum(axis=1, keepdims=True)
  py = pxy.sum(axis=0, keepdims=True)
  nz = pxy > 0
  return float(np.sum(pxy[nz] * np.log(pxy[nz] / (px @ py)[nz])))


def mutual_information_matrix(codes: np.ndarray, factors: np.ndarray,
                              num_bins: int = NUM_BINS) -> Tuple[np.ndarray, np.ndarray]:
  """-> MI f[D, K] between discretised codes and factors, and factor entropies f[K]."""
  c = histogram_discretize(codes, num_bins)
  f = discretize_factors(factors, num_bins)
  mi = np.array([[discrete_mutual_info(c[:, d], f[:, k]) for k in range(f.shape[1])]
                 for d in range(c.shape[1])])
  entropy = np.array([discrete_entropy(f[:, k]) for k in range(f.shape[1])])
  return mi, entropy


def mig(codes: np.ndarray, factors: np.ndarray, num_bins: int = NUM_BINS) -> Dict[str, object]:
  """Mutual information gap. codes f[N, D], factors f[N, K]."""
  codes = np.asarray(codes)
  mi, entropy = mutual_information_matrix(codes, factors, num_bins)
  if mi.shape[0] < 2:
    top2 = np.concatenate([mi, np.zeros_like(mi)], axis=0)
  else:
    top2 = np.sort(mi, axis=0)[::-1][:2]
  valid = entropy > 0
  gaps = np.full(entropy.shape, np.nan)
  gaps[valid] = (top2[0, valid] - top2[1, valid]) / entropy[valid]
  return {"mig": float(np.nanmean(gaps)) if valid.any() else float("nan"),
          "mig_per_factor": gaps, "mutual_information": mi, "factor_entropy": entropy}


# ---------------------------------------------------------------- gradient-boosted trees


class GradientBoostedTrees:
  """Histogram gradient-boosted regression trees (squared loss) for one target."""

  def __init__(self, num_trees: int = 100, depth: int = 3, learning_rate: float = 0.1,
               num_bins: int = 32, min_leaf: int = 5):
    self.num_trees = num_trees
    self.depth = depth
    self.learning_rate = learning_rate
    self.num_bins = num_bins
    self.min_leaf = min_leaf

  def _bin(self, x: np.ndarray) -> np.ndarray:
    return np.stack([np.searchsorted(e, x[:, d], side="right")
                     for d, e in enumerate(self.edges_)], axis=1)

  def fit(self, x: np.ndarray, y: np.ndarray) -> "GradientBoostedTrees":
    """x f[N, D], y f[N]."""
    x = np.asarray(x, np.float64)
    y = np.asarray(y, np.float64)
    n, d = x.shape
    qs = np.linspace(0.0, 1.0, self.num_bins + 1)[1:-1]
    self.edges_ = [np.unique(np.quantile(x[:, j], qs)) for j in range(d)]
    xb = self._bin(x)  # [N, D] in 0..B-1
    nb = self.num_bins
    self.bias_ = float(y.mean())
    self.importance_ = np.zeros(d)
    self.trees_: List[Tuple[List[np.ndarray], List[np.ndarray], np.ndarray]] = []
    pred = np.full(n, self.bias_)
    cols = np.arange(d)[None, :] * nb
    for _ in range(self.num_trees):
      r = y - pred
      node = np.zeros(n, np.int64)
      feats, bins = [], []
      for level in range(self.depth):
        nodes = 2 ** level
        idx = (node[:, None] * d * nb + cols + xb).ravel()
        size = nodes * d * nb
        sums = np.bincount(idx, np.repeat(r, d), size).reshape(nodes, d, nb)
        counts = np.bincount(idx, minlength=size).reshape(nodes, d, nb).astype(np.float64)
        cl = np.cumsum(counts, axis=-1)[..., :-1]
        sl = np.cumsum(sums, axis=-1)[..., :-1]
        ct = counts.sum(-1, keepdims=True)
        st = sums.sum(-1, keepdims=True)
        cr, sr = ct - cl, st - sl
        ok = (cl >= self.min_leaf) & (cr >= self.min_leaf)
        with np.errstate(divide="ignore", invalid="ignore"):
          gain = np.where(ok, sl ** 2 / cl + sr ** 2 / cr - st ** 2 / ct, -np.inf)
        flat = gain.reshape(nodes, -1)
        best = np.argmax(flat, axis=1)
        best_gain = flat[np.arange(nodes), best]
        split = best_gain > 1e-12
        f = np.where(split, best // (nb - 1), 0)
        b = np.where(split, best % (nb - 1), nb)  # bin > nb never holds: no split
        np.add.at(self.importance_, f[split], best_gain[split])
        feats.append(f)
        bins.append(b)
        node = 2 * node + (xb[np.arange(n), f[node]] > b[node])
      leaves = 2 ** self.depth
      leaf_sum = np.bincount(node, r, leaves)
      leaf_cnt = np.bincount(node, minlength=leaves)
      values = self.learning_rate * leaf_sum / np.maximum(leaf_cnt, 1)
      self.trees_.append((feats, bins, values))
      pred = pred + values[node]
    return self

  def predict(self, x: np.ndarray) -> np.ndarray:
    xb = self._bin(np.asarray(x, np.float64))
    n = xb.shape[0]
    pred = np.full(n, self.bias_)
    for feats, bins, values in self.trees_:
      node = np.zeros(n, np.int64)
      for f, b in zip(feats, bins):
        node = 2 * node + (xb[np.arange(n), f[node]] > b[node])
      pred = pred + values[node]
    return pred


# ---------------------------------------------------------------- DCI


def importance_matrix(codes: np.ndarray, factors: np.ndarray, test_fraction: float = 0.25,
                      seed: int = 0, **gbt_kwargs) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
  """-> R f[D, K] (columns sum to 1, or 0 for a constant factor), train and test R^2 f[K]."""
  codes = np.asarray(codes, np.float64)
  factors = np.asarray(factors, np.float64)
  n, k_factors = factors.shape
  perm = np.random.RandomState(seed).permutation(n)
  n_test = max(1, int(round(test_fraction * n)))
  test, train = perm[:n_test], perm[n_test:]
  imp = np.zeros((codes.shape[1], k_factors))
  r2_train = np.zeros(k_factors)
  r2_test = np.zeros(k_factors)
  for k in range(k_factors):
    y = factors[:, k]
    if np.std(y[train]) == 0:
      continue
    model = GradientBoostedTrees(**gbt_kwargs).fit(codes[train], y[train])
    total = model.importance_.sum()
    if total > 0:
      imp[:, k] = model.importance_ / total
    # R^2 against the factor's variance over all frames: a held-out split on which a rare
    # factor (a lifted yellow cube) barely varies would otherwise divide by ~0 (seen on the
    # H200 with 256 eval frames: R^2 of -365).
    var = np.var(y)
    for idx, out in ((train, r2_train), (test, r2_test)):
      mse = np.mean((model.predict(codes[idx]) - y[idx]) ** 2)
      out[k] = 1.0 - mse / var
  return imp, r2_train, r2_test


def _normalised_entropy(p: np.ndarray, axis: int) -> np.ndarray:
  """Entropy of p normalised along axis, in base p.shape[axis] (so in [0, 1])."""
  n = p.shape[axis]
  if n <= 1:
    return np.zeros(np.delete(p.shape, axis))
  q = p + 1e-11
  q = q / q.sum(axis=axis, keepdims=True)
  return -np.sum(q * np.log(q), axis=axis) / np.log(n)


def dci_from_importance(imp: np.ndarray) -> Dict[str, float]:
  """Disentanglement and completeness of an importance matrix f[D, K]."""
  imp = np.abs(np.asarray(imp, np.float64))
  total = imp.sum()
  if total == 0:
    return {"disentanglement": 0.0, "completeness": 0.0}
  per_code = 1.0 - _normalised_entropy(imp, axis=1)  # [D]
  per_factor = 1.0 - _normalised_entropy(imp, axis=0)  # [K]
  return {"disentanglement": float(np.sum(per_code * imp.sum(axis=1) / total)),
          "completeness": float(np.sum(per_factor * imp.sum(axis=0) / total))}


def dci(codes: np.ndarray, factors: np.ndarray, **kwargs) -> Dict[str, object]:
  """DCI scores of codes f[N, D] against factors f[N, K]."""
  imp, r2_train, r2_test = importance_matrix(codes, factors, **kwargs)
  out = dci_from_importance(imp)
  varying = imp.sum(axis=0) > 0  # factors that got a regressor (not constant on train)
  mean = lambda r: float(np.mean(r[varying])) if np.any(varying) else 0.0
  out.update(informativeness=mean(r2_test), informativeness_train=mean(r2_train),
             informativeness_per_factor=r2_test, importance=imp)
  return out


# ---------------------------------------------------------------- keypoints


def keypoint_distances(keypoints_px: np.ndarray, centres_px: np.ndarray) -> np.ndarray:
  """keypoints f[B, K, 2], centres f[B, N, 2] (pixels) -> nearest distance f[B, N]."""
  kp = np.asarray(keypoints_px, np.float64)
  c = np.asarray(centres_px, np.float64)
  d = np.linalg.norm(kp[:, None, :, :] - c[:, :, None, :], axis=-1)  # [B, N, K]
  return d.min(axis=-1)


def mask_centroids(segmentation: np.ndarray, labels: Sequence[int]) -> Tuple[np.ndarray, np.ndarray]:
  """Per-image centroid (x, y) in pixels of each label's mask, pixel (row i, col j) centred at
  (j + 0.5, i + 0.5) as keypoints_to_pixels: segmentation i[B, H, W] -> (f32[B, N, 2],
  visible bool[B, N]); an absent label gives (nan, nan) and visible False."""
  seg = np.asarray(segmentation)
  b, h, w = seg.shape
  cols = np.arange(w) + 0.5
  rows = np.arange(h) + 0.5
  centres = np.full((b, len(labels), 2), np.nan, np.float32)
  visible = np.zeros((b, len(labels)), bool)
  for n, label in enumerate(labels):
    mask = seg == label  # [B, H, W]
    count = mask.sum(axis=(1, 2))
    visible[:, n] = count > 0
    safe = np.maximum(count, 1)
    centres[:, n, 0] = np.where(count > 0, (mask.sum(axis=1) * cols).sum(axis=1) / safe, np.nan)
    centres[:, n, 1] = np.where(count > 0, (mask.sum(axis=2) * rows).sum(axis=1) / safe, np.nan)
  return centres, visible


def keypoint_summary(distances: np.ndarray, visible: Optional[np.ndarray] = None,
                     threshold: float = 2.0, names: Optional[Sequence[str]] = None
                     ) -> Dict[str, object]:
  """Mean distance and fraction of frames within `threshold` px, per object (visible frames)."""
  distances = np.asarray(distances, np.float64)
  if visible is None:
    visible = np.ones(distances.shape, bool)
  names = list(names) if names is not None else [str(i) for i in range(distances.shape[1])]
  out = {"threshold_px": threshold}
  fractions = []
  for i, name in enumerate(names):
    v = np.asarray(visible)[:, i]
    d = distances[v, i]
    frac = float(np.mean(d <= threshold)) if d.size else float("nan")
    out[f"{name}_mean_px"] = float(d.mean()) if d.size else float("nan")
    out[f"{name}_within"] = frac
    fractions.append(frac)
  out["min_within"] = float(np.nanmin(fractions)) if fractions else float("nan")
  out["mean_px"] = float(np.nanmean(distances[np.asarray(visible)]))
  return out


# ---------------------------------------------------------------- dimension selection


def priority_factors(factor_names: Sequence[str], priority: Sequence[str] = ("green", "yellow"),
                     axes: Sequence[str] = ("x", "y", "z")) -> List[int]:
  """Indices of the priority objects' factors, object by object.

  Position factors named "<object>_<axis>" (e.g. green_x, green_y, green_z) when the
  dataset has them; otherwise every factor whose name contains the object's name.
  """
  order: List[int] = []
  for p in priority:
    exact = [factor_names.index(f"{p}_{a}") for a in axes if f"{p}_{a}" in factor_names]
    loose = [i for i, n in enumerate(factor_names) if p in n.lower()]
    order += [i for i in (exact or loose) if i not in order]
  return order


def select_dimensions(importance: np.ndarray, factor_names: Sequence[str], k: int,
                      priority: Sequence[str] = ("green", "yellow")) -> Tuple[int, ...]:
  """k code dims: round-robin over the priority factors, each taking its most important free dim.

  The factors (`priority_factors`) are the green cube's position (first: the lift
  task's cube), then the yellow cube's (stack / push). With k = 2 that is the most
  important dim for green_x and for green_y; with k = 16, rounds over green and
  yellow x, y, z. Falls back to all factors when no name matches.
  """
  imp = np.asarray(importance, np.float64)
  if k > imp.shape[0]:
    raise ValueError(f"cannot select {k} of {imp.shape[0]} dims")
  order = priority_factors(factor_names, priority) or list(range(imp.shape[1]))
  chosen: List[int] = []
  i = 0
  while len(chosen) < k:
    f = order[i % len(order)]
    scores = imp[:, f].copy()
    scores[chosen] = -np.inf
    chosen.append(int(np.argmax(scores)))
    i += 1
  return tuple(chosen)
