"""Memory of the default device, for the benchmark binaries.

`peak_gib` is XLA's own count: it leaves out what MuJoCo Warp allocates outside XLA's pool (its
kernels, CUDA graphs and memory pool) and each process's CUDA context. `process_gib` is what the
driver says this process holds (nvidia-smi), which is what decides how many jobs fit on one card.
"""

import os
import subprocess
from typing import Optional

import jax


def _stat_gib(*names: str) -> Optional[float]:
  """The first of XLA's memory statistics `names` that jax.devices()[0] reports, in GiB."""
  stats = jax.devices()[0].memory_stats() or {}
  value = next((stats[n] for n in names if n in stats), None)
  return None if value is None else value / 2**30


def peak_gib() -> Optional[float]:
  """Peak bytes in use on jax.devices()[0], in GiB; None where the backend does not report it."""
  return _stat_gib("peak_bytes_in_use")


def pool_gib() -> Optional[float]:
  """Bytes XLA's allocator holds from the driver on jax.devices()[0] (its pool, used or not),
  in GiB; None where the backend does not report it."""
  return _stat_gib("pool_bytes", "bytes_reserved")


def process_mib_from_csv(text: str, pid: int) -> Optional[float]:
  """MiB that process `pid` holds, summed over GPUs, from the output of `nvidia-smi
  --query-compute-apps=pid,used_memory --format=csv,noheader,nounits`; None if it is not listed."""
  total, found = 0.0, False
  for line in text.splitlines():
    fields = [f.strip() for f in line.split(",")]
    if len(fields) < 2 or not fields[0].isdigit():
      continue
    if int(fields[0]) == pid:
      try:
        total += float(fields[1])
      except ValueError:  # "[N/A]" where the driver does not count per process
        return None
      found = True
  return total if found else None


def process_gib(pid: Optional[int] = None) -> Optional[float]:
  """GPU memory this process (or `pid`) holds by the driver's count, in GiB: XLA's pool, what
  MuJoCo Warp allocates beside it and the CUDA context. None without nvidia-smi, or where the
  process is not listed (e.g. in another PID namespace than the driver's)."""
  try:
    out = subprocess.run(
        ["nvidia-smi", "--query-compute-apps=pid,used_memory", "--format=csv,noheader,nounits"],
        capture_output=True, text=True, timeout=20, check=True).stdout
  except (OSError, subprocess.SubprocessError):
    return None
  mib = process_mib_from_csv(out, os.getpid() if pid is None else pid)
  return None if mib is None else mib / 1024
