"""Pytrees as flat '/'-named arrays, for the small .npz exports kept in git (agent warm starts,
frozen representations).

  path_names(key_path) -> ('learner', 'policy_params', ...)  the names orbax stores a leaf under
  flat(tree) -> {names: leaf}
  half_if_exact_enough(x)  float16 where a float32 array is finite within float16's range
"""

from typing import Any, Dict, Tuple

import jax
import numpy as np


def path_names(path) -> Tuple[str, ...]:
  """A jax key path as the names orbax stores it under (attribute, dict key, index)."""
  names = []
  for k in path:
    for attr in ("name", "key", "idx"):
      if hasattr(k, attr):
        names.append(str(getattr(k, attr)))
        break
    else:
      names.append(str(k))
  return tuple(names)


def flat(tree: Any) -> Dict[Tuple[str, ...], Any]:
  leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
  return {path_names(p): x for p, x in leaves}


def half_if_exact_enough(x: np.ndarray) -> np.ndarray:
  """float16 when x is float32 and finite within float16's range, else x."""
  if x.dtype != np.float32 or x.size == 0:
    return x
  if not np.all(np.isfinite(x)) or np.max(np.abs(x)) >= np.finfo(np.float16).max:
    return x
  return x.astype(np.float16)
