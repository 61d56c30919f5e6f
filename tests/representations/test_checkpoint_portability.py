"""Checkpoints load on a machine of another topology than the one that saved them (a GPU run's
representation read on a CPU): saved on virtual device 1 of 2, loaded in a 1-device process."""

import os
import subprocess
import sys

from repmatters import cpu_flags

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

SAVE = """
import jax, numpy as np
from repmatters import representations
from repmatters.representations import synthetic, train
rep = representations.make("transporter", "full", image_size=16, filters=(4, 4, 8, 8),
                           refine_filters=8)
batch = train.device_batch(synthetic.MovingSquares(16, 2, pairs=True).sample())
state = train.create_train_state(rep, jax.random.PRNGKey(0), batch)
state = jax.device_put(state, jax.devices()[1])  # as on a device the loader does not have
meta = {"name": rep.name, "size": "full", "image_size": 16,
        "overrides": {"filters": [4, 4, 8, 8], "refine_filters": 8}, "data": {}}
ckpt = train.Checkpointer(train.checkpoint_dir(WORKDIR))
ckpt.save(state, meta)
ckpt.close()
np.save(WORKDIR + "/z.npy", np.asarray(rep.encode_full(state.params, batch["target"])))
np.save(WORKDIR + "/images.npy", np.asarray(batch["target"]))
"""

LOAD = """
import jax, numpy as np
from repmatters.representations import train
assert len(jax.devices()) == 1
rep, params = train.load_representation(WORKDIR)
z = np.asarray(rep.encode_full(params, np.load(WORKDIR + "/images.npy")))
np.testing.assert_allclose(z, np.load(WORKDIR + "/z.npy"), rtol=1e-5, atol=1e-6)
print("loaded", rep.name, z.shape)
"""


def _python(code, workdir, devices):
  flags = os.environ.get("XLA_FLAGS", "")   # the suite's (conftest.py): CPU speed flags
  if devices > 1:
    flags = cpu_flags.with_flag(flags, "--xla_force_host_platform_device_count=%d" % devices)
  env = dict(os.environ, XLA_FLAGS=flags, JAX_PLATFORMS="cpu")
  proc = subprocess.run([sys.executable, "-c", "WORKDIR = %r\n" % workdir + code], cwd=ROOT,
                        env=env, capture_output=True, text=True, timeout=300)
  assert proc.returncode == 0, proc.stderr[-3000:]
  return proc.stdout


def test_representation_checkpoint_loads_on_another_topology(tmp_path):
  _python(SAVE, str(tmp_path), devices=2)
  assert "loaded transporter" in _python(LOAD, str(tmp_path), devices=1)
