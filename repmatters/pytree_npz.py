"""Pytrees as flat '/'-named arrays, for the small .npz exports kept in git (agent warm starts,
frozen representations).

  path_names(key_path) -> ('learner', 'policy_params', ...)  the names orbax stores a leaf under
  flat(tree) -> {names: leaf}
  half_if_exact_enough(x)  float16 where a float32 array is finite within float16's range
  fill(tree, arrays, ...)  the tree with its leaves read back from such arrays
"""

from typing import Any, Callable, Dict, Optional, Tuple

import jax
import jax.numpy as jnp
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


def fill(tree: Any, arrays: Dict[str, np.ndarray], what: str, owner: str,
         source: Optional[Callable[[Tuple[str, ...]], Optional[Tuple[str, ...]]]] = None,
         hint: str = "") -> Any:
  """`tree` (arrays or ShapeDtypeStructs) with its leaves taken from `arrays` (by '/'-joined
  names) in the tree's dtypes. `source(names)` gives the names a leaf is read from (None: keep
  the tree's leaf); by default its own. ValueError, naming `what` (e.g. 'warm start x.npz') and
  `owner` (e.g. 'this program'), for a missing leaf, another shape, or arrays the tree lacks."""
  used = set()

  def take(path, ref):
    names = path_names(path)
    src = names if source is None else source(names)
    if src is None:
      return ref
    key = "/".join(src)
    if key not in arrays:
      raise ValueError("%s has no %s" % (what, key))
    x = arrays[key]
    if tuple(x.shape) != tuple(ref.shape):
      raise ValueError("%s: %s has shape %s, %s's %s%s"
                       % (what, key, tuple(x.shape), owner, tuple(ref.shape), hint))
    used.add(key)
    return jnp.asarray(x, ref.dtype)

  out = jax.tree_util.tree_map_with_path(take, tree)
  extra = sorted(set(arrays) - used)
  if extra:
    raise ValueError("%s holds leaves %s lacks: %s" % (what, owner, extra[:5]))
  return out
