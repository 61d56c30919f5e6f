"""Test configuration: the CPU-speed XLA flag before jax is imported, CPU only.

`repmatters.cpu_flags` adds `--xla_cpu_use_fusion_emitters=false` to XLA_FLAGS (for the jaxlib
versions that know it; FACTS §4: without it MJX is ~1000x slower on CPU). It imports no jax.
"""

import os

from repmatters import cpu_flags

cpu_flags.set_cpu_flags()
os.environ.setdefault("JAX_PLATFORMS", "cpu")

# Tests compile many MJX programs and run each for a few small steps, so XLA's CPU compile time
# is most of the suite: without LLVM's optimisation passes it compiles about 40% faster, and only
# the tests that train for long run slower (suite on 2 CPU cores, 2026-12-18: 1833 s -> 1007 s;
# the Transporter tracking test 96 s -> 110 s). Binaries and the GPU keep the default level.
# Tests that start subprocesses pass this XLA_FLAGS on.
os.environ["XLA_FLAGS"] = cpu_flags.with_flag(os.environ.get("XLA_FLAGS", ""),
                                              "--xla_backend_optimization_level=0",
                                              name="--xla_backend_optimization_level")

# One persistent XLA compilation cache for the test run (and later runs of this checkout): the two
# xdist workers and the binaries the tests start as subprocesses compile many of the same MJX
# programs. Keyed by the program, the XLA flags and the jax version, so a stale entry is never
# read. Set JAX_COMPILATION_CACHE_DIR to move it; tests that check caching use their own.
os.environ.setdefault(
    "JAX_COMPILATION_CACHE_DIR",
    os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), ".pytest_cache",
                 "jax"))
