"""XLA settings that must be made before jax starts its CPU backend.

On CPU, XLA's fusion emitters make MJX kinematics of a deep chain ~1000x slower (FACTS §4).
Importing `repmatters` (or this module) before jax adds `--xla_cpu_use_fusion_emitters=false` to
XLA_FLAGS, but only for jaxlib < 0.11: newer XLA builds (jaxlib 0.11.2 on the GPU machine,
2026-12-12) no longer know the flag and abort on unknown XLA flags.

On a machine with fewer than MIN_INTRA_OP_THREADS cores it also sets NPROC, which sizes XLA's
intra-op thread pool (PJRT's DefaultThreadPoolSize reads it; default: the cores). MJX's batched
Cholesky runs as jaxlib's `lapack_spotrf_ffi`, which splits a batch over that pool and blocks its
worker until the pieces are done; when every worker is in such a call nobody runs the pieces,
and on a 2-core machine (jax 0.10.2) any MJX batch of about 64 envs or more stopped for good
(BUILD_NOTES, sessions 13 and 20). With 8 workers the same batches finish. Set NPROC yourself to
choose another size.
"""

import importlib.metadata
import os
import sys

FLAG = "--xla_cpu_use_fusion_emitters=false"


def _jaxlib_knows_flag() -> bool:
  try:
    version = importlib.metadata.version("jaxlib")
  except importlib.metadata.PackageNotFoundError:
    return False
  try:
    major, minor = (int(v) for v in version.split(".")[:2])
  except ValueError:
    return False
  return (major, minor) < (0, 11)


def with_flag(flags: str, flag: str, name: str = None) -> str:
  """An XLA_FLAGS value with `flag` appended, unless `name` (default: `flag` itself) is in it."""
  if (name or flag) in flags:
    return flags
  return (flags + " " + flag).strip()


MIN_INTRA_OP_THREADS = 8


def schedulable_cores() -> int:
  try:
    return len(os.sched_getaffinity(0))
  except AttributeError:  # not Linux
    return os.cpu_count() or 1


def set_cpu_thread_pool() -> None:
  """NPROC = MIN_INTRA_OP_THREADS on machines with fewer cores, unless NPROC is set."""
  if "NPROC" not in os.environ and schedulable_cores() < MIN_INTRA_OP_THREADS:
    os.environ["NPROC"] = str(MIN_INTRA_OP_THREADS)


def set_cpu_flags() -> None:
  set_cpu_thread_pool()
  flags = os.environ.get("XLA_FLAGS", "")
  if FLAG in flags or not _jaxlib_knows_flag():
    return
  os.environ["XLA_FLAGS"] = with_flag(flags, FLAG)
  if "jax" in sys.modules:
    import warnings  # pylint: disable=import-outside-toplevel
    warnings.warn("repmatters imported after jax: set XLA_FLAGS=%s before importing jax" % FLAG)


set_cpu_flags()
