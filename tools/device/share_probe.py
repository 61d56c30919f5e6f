"""One of N processes that share a GPU, as a study's jobs do: imports what train_agent imports
first (repmatters.sim runs its first jitted program at import), then holds one 256 MiB array and
compiles a fused matmul, and prints one line: `probe <k> ok: <what XLA got>` or
`probe <k> FAILED: <last error line>`.

Run by experiments/device_suite.sh's share_probe stage (PROBE_JOBS at once, each with
XLA_PYTHON_CLIENT_MEM_FRACTION set): session 36's seven study jobs under CUDA MPS, with MuJoCo
Warp installed, all ran out of memory at their first program, at a share of 0.129 each that
seven programs had used in session 35 without Warp. The probe tells which setting does it in
seconds, not a call.
"""

import sys
import time


def main(index: str, hold_s: float = 0.0) -> int:
  """Probe `index`; keeps its memory `hold_s` seconds more, so that the N probes overlap."""
  started = time.time()
  try:
    import jax  # pylint: disable=import-outside-toplevel
    import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
    import repmatters.sim  # pylint: disable=import-outside-toplevel,unused-import
    held = jnp.ones((64, 1024, 1024), jnp.float32).block_until_ready()  # 256 MiB
    # A fused matmul, which XLA autotunes on a GPU (session 36's second failure came there:
    # "No candidates could be compiled").
    x = jnp.ones((512, 256), jnp.float32)
    jax.jit(lambda a, b: jnp.tanh(a @ b.T) * 2.0)(x, x).block_until_ready()
    stats = jax.devices()[0].memory_stats() or {}
    limit = stats.get("bytes_limit")
    got = ("XLA pool %.2f GiB" % (limit / 2**30)) if limit else "no pool (%s)" % (
        jax.devices()[0].platform)
    print("probe %s ok: %s, %.0f s, %d bytes held" % (index, got, time.time() - started,
                                                     held.nbytes), flush=True)
    time.sleep(hold_s)
    return 0
  except Exception as e:  # pylint: disable=broad-except
    lines = [line for line in str(e).splitlines() if line.strip()] or [type(e).__name__]
    print("probe %s FAILED after %.0f s: %s: %s" % (index, time.time() - started,
                                                    type(e).__name__, lines[0][:300]), flush=True)
    return 1


if __name__ == "__main__":
  sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "0",
               float(sys.argv[2]) if len(sys.argv) > 2 else 0.0))
