"""XLA flags that must be set before jax is imported.

On CPU, XLA's fusion emitters make MJX kinematics of a deep chain ~1000x slower
(FACTS §4). Importing `repmatters` (or this module) before jax adds
`--xla_cpu_use_fusion_emitters=false` to XLA_FLAGS; the flag is ignored on GPU.
"""

import os
import sys

FLAG = "--xla_cpu_use_fusion_emitters=false"


def set_cpu_flags() -> None:
  flags = os.environ.get("XLA_FLAGS", "")
  if FLAG not in flags:
    os.environ["XLA_FLAGS"] = (flags + " " + FLAG).strip()
  if "jax" in sys.modules and FLAG not in flags:
    # jax already initialised its backends? then the flag may not take effect.
    import warnings
    warnings.warn("repmatters imported after jax: set XLA_FLAGS=%s before importing jax" % FLAG)


set_cpu_flags()
