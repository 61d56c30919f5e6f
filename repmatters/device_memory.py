"""Peak memory of the default device, for the benchmark binaries."""

from typing import Optional

import jax


def peak_gib() -> Optional[float]:
  """Peak bytes in use on jax.devices()[0], in GiB; None where the backend does not report it."""
  stats = jax.devices()[0].memory_stats() or {}
  peak = stats.get("peak_bytes_in_use")
  return None if peak is None else peak / 2**30
