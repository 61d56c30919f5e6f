"""Writes the warm start of a training workdir's newest checkpoint (repmatters/agents/warm_start.py).

  python experiments/export_warm_start.py --workdir=runs/s14/agent_push \
      --out=docs/warm_starts/push_state.npz
  python experiments/train_agent.py --task=push --workdir=runs/push_more \
      --warm_start=docs/warm_starts/push_state.npz

A few MB (params in float16, duals, normaliser, scheduler tables, counters) instead of the
checkpoint's ~15 MB, so that a run can go on in a later session from git.
"""

import repmatters  # noqa: F401  (sets XLA flags before jax is imported)

import json
import os

from absl import app, flags

from repmatters.agents import warm_start
from repmatters import quiet_logs

FLAGS = flags.FLAGS
flags.DEFINE_string("workdir", None, "training workdir (its newest checkpoint)")
flags.DEFINE_string("out", "", "output .npz (default <workdir>/warm_start.npz)")
flags.mark_flag_as_required("workdir")


def main(argv):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  del argv
  out = FLAGS.out or os.path.join(FLAGS.workdir, "warm_start.npz")
  if not out.endswith(".npz"):
    raise app.UsageError("--out must end in .npz, got %r" % out)
  info = warm_start.export(FLAGS.workdir, out)
  info["bytes"] = os.path.getsize(out)
  info["path"] = out
  print(json.dumps({k: v for k, v in info.items() if k != "spec"}, sort_keys=True))


if __name__ == "__main__":
  app.run(main)
