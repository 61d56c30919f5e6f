"""Writes a trained representation's export (repmatters/representations/export.py).

  python experiments/export_representation.py --workdir=runs/s27/rep_monet \
      --out_dir=docs/representations/monet
  python experiments/train_agent.py --task=lift --inputs=monet --representation_size=16 \
      --representation_dir=docs/representations/monet

Params in float16 plus the checkpoint's meta and the embedding ranges found beside it: MONet's
2 MB instead of a checkpoint with Adam's moments, so that trained models can live in git and
travel to the GPU machine beside MuJoCo Warp. Every binary that takes a representation directory
reads an export as it reads a training workdir.
"""

import repmatters  # noqa: F401  (sets XLA flags before jax is imported)

import json
import os

from absl import app, flags

from repmatters import quiet_logs
from repmatters.representations import export

FLAGS = flags.FLAGS
flags.DEFINE_string("workdir", None, "train_representation.py workdir (its newest checkpoint)")
flags.DEFINE_string("out_dir", None, "directory to write params.npz, meta.json and ranges into")
flags.mark_flags_as_required(["workdir", "out_dir"])


def main(argv):
  del argv
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  if os.path.abspath(FLAGS.out_dir) == os.path.abspath(FLAGS.workdir):
    raise app.UsageError("--out_dir must differ from --workdir (an export directory holds no "
                         "checkpoints)")
  info = export.export(FLAGS.workdir, FLAGS.out_dir)
  print(json.dumps(info, sort_keys=True))


if __name__ == "__main__":
  app.run(main)
