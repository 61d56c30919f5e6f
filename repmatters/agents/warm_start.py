"""Warm starts: what a run learned, in a few MB, to start a later run from.

A checkpoint with its env state and optimiser moments is about 15 MB per task, too big to keep
in git and to carry through the device tool's 64 MiB limit beside MuJoCo Warp. A warm start keeps
only what the run learned:
- the policy and critic params (float16 where every value fits it, else float32),
- the MPO duals, the observation normaliser and the update count,
- the scheduler's tables and statistics (not its per-env episode state),
- the env-step and iteration counters (so that curves continue where the run stopped).
A run started from it takes those, sets its target networks to the params, and keeps its own
fresh optimiser moments, empty replay and new episodes.

  export(workdir, path)              latest checkpoint of a workdir -> .npz
  apply(state, path) -> state, meta  a fresh TrainState with the warm start's values
"""

import json
import os
import zipfile
from typing import Any, Dict, Sequence, Tuple

import numpy as np

from repmatters import pytree_npz
from repmatters import quiet_logs
from repmatters.agents import checkpoint as checkpoint_lib

FORMAT = 1
# Name-tuple prefixes of the TrainState leaves a warm start keeps (the scheduler's without its
# per-env fields, checkpoint.PER_ENV_FIELDS).
KEPT = (
    ("learner", "policy_params"), ("learner", "critic_params"), ("learner", "duals"),
    ("learner", "normalizer"), ("learner", "num_updates"), ("scheduler",),
    ("env_steps",), ("iterations",),
)
# Leaves stored in float16 when every value fits it (the network weights).
HALF = (("learner", "policy_params"), ("learner", "critic_params"))
# Target params <- the params they track.
TARGETS = {("learner", "target_policy_params"): ("learner", "policy_params"),
           ("learner", "target_critic_params"): ("learner", "critic_params")}
_META = "__meta__"


def _under(names: Tuple[str, ...], prefixes: Sequence[Tuple[str, ...]]) -> bool:
  return any(names[:len(p)] == p for p in prefixes)


def _kept(names: Tuple[str, ...]) -> bool:
  return _under(names, KEPT) and not _under(names, checkpoint_lib.PER_ENV_FIELDS)


def export(workdir: str, path: str) -> Dict[str, Any]:
  """Writes the warm start of `workdir`'s newest checkpoint to `path` (.npz); returns its meta."""
  directory = os.path.join(workdir, "checkpoints")
  if not os.path.isdir(directory):  # (the Checkpointer would create it)
    raise FileNotFoundError("no checkpoint under %s" % directory)
  ckpt = checkpoint_lib.Checkpointer(directory, save_replay=False)
  try:
    step = ckpt.latest_step()
    if step is None:
      raise FileNotFoundError("no checkpoint under %s" % directory)
    # Read on its own, the state item has no metadata file (the composite checkpoint keeps it a
    # level up, at the step), so orbax's warning that it is missing is expected.
    with quiet_logs.hidden_messages("Metadata file does not exist"):
      raw = ckpt.restore_raw("state", step)
    meta = ckpt.read_meta(step)
  finally:
    ckpt.close()
  arrays = {}
  for names, x in pytree_npz.flat(raw).items():
    if not _kept(names):
      continue
    x = np.asarray(x)
    arrays["/".join(names)] = pytree_npz.half_if_exact_enough(x) if _under(names, HALF) else x
  missing = [p for p in KEPT if not any(k.split("/")[:len(p)] == list(p) for k in arrays)]
  if missing:
    raise ValueError("checkpoint of %s lacks %s" % (workdir, ["/".join(p) for p in missing]))
  info = {"format": FORMAT, "source": os.path.abspath(workdir), "checkpoint_step": int(step),
          "env_steps": int(np.asarray(raw["env_steps"])),
          "wall_clock_s": float(meta.get("wall_clock_s", 0.0)),
          "task_names": list(meta.get("task_names", [])), "spec": meta.get("spec", {})}
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  tmp = path + ".tmp.npz"
  np.savez_compressed(tmp, **arrays, **{_META: np.array(json.dumps(info, sort_keys=True))})
  os.replace(tmp, path)
  return info


def read(path: str) -> Tuple[Dict[str, np.ndarray], Dict[str, Any]]:
  """The arrays (by '/'-joined leaf path) and the meta of a warm start; ValueError for a file
  that is not one (a warm start is the .npz that experiments/export_warm_start.py writes)."""
  not_one = ("%s is not a warm start: --warm_start takes the .npz that "
             "experiments/export_warm_start.py writes" % path)
  try:
    loaded = np.load(path, allow_pickle=False)
  except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
    if isinstance(e, FileNotFoundError):
      raise
    raise ValueError(not_one) from e  # (numpy's words, about pickles, would mislead)
  if not isinstance(loaded, np.lib.npyio.NpzFile):  # a .npy file: one array
    raise ValueError("%s (it holds a single array)" % not_one)
  with loaded as f:
    if _META not in f.files:
      raise ValueError("%s (no %s entry)" % (not_one, _META))
    try:
      arrays = {k: f[k] for k in f.files if k != _META}
      meta = json.loads(str(f[_META]))
    except (ValueError, OSError, zipfile.BadZipFile) as e:
      raise ValueError("%s (%s)" % (not_one, e)) from e
  if meta.get("format") != FORMAT:
    raise ValueError("%s: warm start format %r, this code reads %d"
                     % (path, meta.get("format"), FORMAT))
  return arrays, meta


def apply(state: Any, path: str) -> Tuple[Any, Dict[str, Any]]:
  """`state` (a fresh TrainState) with the kept leaves and the targets taken from the warm
  start at `path`. Raises ValueError where a leaf is missing or has another shape (another
  task's head count, other inputs) and where the warm start holds leaves the program lacks."""
  arrays, meta = read(path)

  def source(names):
    for target, tracked in TARGETS.items():
      if names[:len(target)] == target:
        names = tracked + names[len(target):]
    return names if _kept(names) else None

  out = pytree_npz.fill(state, arrays, "warm start %s" % path, "this program", source,
                        hint=" (another task or inputs?)")
  return out, meta
