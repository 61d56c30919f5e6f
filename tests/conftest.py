"""Test configuration: the CPU-speed XLA flag before jax is imported, CPU only.

`repmatters.cpu_flags` adds `--xla_cpu_use_fusion_emitters=false` to XLA_FLAGS (for the jaxlib
versions that know it; FACTS §4: without it MJX is ~1000x slower on CPU). It imports no jax.
"""

import os

from repmatters import cpu_flags

cpu_flags.set_cpu_flags()
os.environ.setdefault("JAX_PLATFORMS", "cpu")
