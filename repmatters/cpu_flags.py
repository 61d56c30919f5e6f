"""XLA flags that must be set before jax is imported.

On CPU, XLA's fusion emitters make MJX kinematics of a deep chain ~1000x slower (FACTS §4).
Importing `repmatters` (or this module) before jax adds `--xla_cpu_use_fusion_emitters=false` to
XLA_FLAGS, but only for jaxlib < 0.11: newer XLA builds (jaxlib 0.11.2 on the GPU machine,
2026-12-12) no longer know the flag and abort on unknown XLA flags.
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


def set_cpu_flags() -> None:
  flags = os.environ.get("XLA_FLAGS", "")
  if FLAG in flags or not _jaxlib_knows_flag():
    return
  os.environ["XLA_FLAGS"] = with_flag(flags, FLAG)
  if "jax" in sys.modules:
    import warnings  # pylint: disable=import-outside-toplevel
    warnings.warn("repmatters imported after jax: set XLA_FLAGS=%s before importing jax" % FLAG)


set_cpu_flags()
