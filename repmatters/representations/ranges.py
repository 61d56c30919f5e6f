"""Per-dimension range of an embedding over the dataset (appendix "Task Generation").

The feature-control tasks normalise z_i by its minimum and maximum over the training dataset and
clip to that range. `estimate_range` computes them over batches of frames; `save_range` /
`load_range` keep them beside the representation (`range_<size>.json`).
"""

import json
import os
from typing import Any, Dict, Iterable, Optional, Tuple

import jax
import numpy as np

RANGE_FILE = "range_%s.json"


def estimate_range(encode, params, batches: Iterable[Dict[str, Any]]
                   ) -> Tuple[np.ndarray, np.ndarray, int]:
  """(z_min f32[D], z_max f32[D], frames seen) of `encode(params, b['images'])` over `batches`."""
  enc = jax.jit(encode)
  z_min = z_max = None
  n = 0
  for batch in batches:
    z = np.asarray(enc(params, batch["images"]), np.float64)          # [B, D]
    lo, hi = z.min(0), z.max(0)
    z_min = lo if z_min is None else np.minimum(z_min, lo)
    z_max = hi if z_max is None else np.maximum(z_max, hi)
    n += z.shape[0]
  if z_min is None:
    raise ValueError("no batches: cannot estimate an embedding range")
  return z_min.astype(np.float32), z_max.astype(np.float32), n


def constant_dims(z_min: np.ndarray, z_max: np.ndarray, atol: float = 1e-6) -> np.ndarray:
  """Indices of the dimensions that never vary (they give no task)."""
  return np.nonzero(np.asarray(z_max) - np.asarray(z_min) <= atol)[0]


def save_range(directory: str, size: str, z_min, z_max, meta: Optional[Dict[str, Any]] = None
               ) -> str:
  os.makedirs(directory, exist_ok=True)
  path = os.path.join(directory, RANGE_FILE % size)
  record = {"z_min": np.asarray(z_min).tolist(), "z_max": np.asarray(z_max).tolist(),
            "constant_dims": constant_dims(z_min, z_max).tolist(), **(meta or {})}
  tmp = path + ".tmp"
  with open(tmp, "w") as f:
    json.dump(record, f, indent=2)
  os.replace(tmp, path)
  return path


def load_range(directory: str, size: str) -> Optional[Tuple[np.ndarray, np.ndarray]]:
  """(z_min, z_max) saved for `size` in `directory`, or None when there is none."""
  path = os.path.join(directory or "", RANGE_FILE % size)
  if not directory or not os.path.exists(path):
    return None
  with open(path) as f:
    record = json.load(f)
  return np.asarray(record["z_min"], np.float32), np.asarray(record["z_max"], np.float32)
