"""Frozen representations in a few MB, to keep in git and carry to the GPU machine.

A training checkpoint holds the optimiser's moments beside the params (three times their size)
and orbax's many files. An export keeps what an agent needs of a trained model:
- `params.npz`: the params, float16 where every value of a leaf fits it (else float32),
- `meta.json`: the checkpoint's meta (model, size, image size, hyper-parameters, dimension
  selection) plus where and at which step it came from,
- the embedding ranges (`range_<size>.json`) found beside the checkpoint.
`representations.load(name, directory)` and `train.load_representation(directory)` read an export
directory as they read a training workdir.

  export(workdir, out_dir) -> info     newest checkpoint of a workdir -> out_dir
  is_export(directory)                 whether directory holds one
  read(directory) -> (arrays, meta)
  params_like(template, arrays) -> params   (float32 again, in the template's structure)
"""

import glob
import json
import os
import shutil
import zipfile
from typing import Any, Dict, Tuple

import numpy as np

from repmatters import pytree_npz
from repmatters.representations import ranges

FORMAT = 1
PARAMS_FILE = "params.npz"
META_FILE = "meta.json"


def is_export(directory: str) -> bool:
  return bool(directory) and os.path.isfile(os.path.join(directory, PARAMS_FILE))


def export(workdir: str, out_dir: str) -> Dict[str, Any]:
  """Writes the export of `workdir`'s newest checkpoint into `out_dir`; returns its meta."""
  from repmatters.representations import train  # pylint: disable=import-outside-toplevel
  rep, params, meta, step = train.load_checkpoint(workdir)  # its own size: no selection applied
  arrays = {"/".join(names): pytree_npz.half_if_exact_enough(np.asarray(x))
            for names, x in pytree_npz.flat(params).items()}
  halves = sum(a.dtype == np.float16 for a in arrays.values())
  meta = dict(meta)
  meta["export"] = {"format": FORMAT, "source": os.path.abspath(workdir),
                    "checkpoint_step": step,
                    "leaves": len(arrays), "float16_leaves": int(halves),
                    "param_count": int(sum(a.size for a in arrays.values()))}
  os.makedirs(out_dir, exist_ok=True)
  tmp = os.path.join(out_dir, PARAMS_FILE + ".tmp.npz")
  np.savez_compressed(tmp, **arrays)
  os.replace(tmp, os.path.join(out_dir, PARAMS_FILE))
  with open(os.path.join(out_dir, META_FILE + ".tmp"), "w") as f:
    json.dump(meta, f, indent=1, sort_keys=True)
  os.replace(os.path.join(out_dir, META_FILE + ".tmp"), os.path.join(out_dir, META_FILE))
  copied = []
  for path in sorted(glob.glob(os.path.join(workdir, ranges.RANGE_FILE % "*"))):
    if os.path.abspath(os.path.dirname(path)) != os.path.abspath(out_dir):
      shutil.copy(path, out_dir)
    copied.append(os.path.basename(path))
  info = dict(meta["export"], name=rep.name, out_dir=os.path.abspath(out_dir), ranges=copied,
              bytes=os.path.getsize(os.path.join(out_dir, PARAMS_FILE)))
  return info


def read(directory: str) -> Tuple[Dict[str, np.ndarray], Dict[str, Any]]:
  """(arrays by '/'-joined leaf path, meta) of the export in `directory`; ValueError for files
  that are not one (an export is what experiments/export_representation.py writes)."""
  not_one = ("%s is not a representation export (experiments/export_representation.py writes "
             "%s and %s)" % (directory, PARAMS_FILE, META_FILE))
  meta_path = os.path.join(directory, META_FILE)
  if not os.path.isfile(meta_path):
    raise ValueError("%s: no %s" % (not_one, META_FILE))
  try:
    with open(meta_path) as f:
      meta = json.load(f)
    with np.load(os.path.join(directory, PARAMS_FILE), allow_pickle=False) as f:
      arrays = {k: f[k] for k in f.files}
  except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
    raise ValueError("%s (%s)" % (not_one, e)) from e
  got = meta.get("export", {}).get("format")
  if got != FORMAT:
    raise ValueError("%s: export format %r, this code reads %d" % (directory, got, FORMAT))
  return arrays, meta


def params_like(template: Any, arrays: Dict[str, np.ndarray], where: str = "") -> Any:
  """`template`'s structure (arrays or ShapeDtypeStructs) filled from `arrays`, in its dtypes.
  ValueError for a missing leaf, another shape, or leaves the template lacks."""
  return pytree_npz.fill(template, arrays, "export %s" % where, "the model")
