"""One of N processes that share a GPU, as a study's jobs do: takes the memory share
run_sweep gives each of N concurrent jobs (run_sweep.memory_share, unless an XLA_PYTHON_CLIENT_*
setting is already there), imports what train_agent imports first (repmatters.sim runs its first
jitted program at import), holds one 256 MiB array, compiles a fused matmul, then builds the lift
env (MuJoCo Warp physics where installed, as a study's runs) and resets and steps `envs` of them,
and prints one line: `probe <k> ok: <what XLA got>` or `probe <k> FAILED: <last error line>`.

Run by experiments/device_suite.sh's share_probe stage (PROBE_JOBS at once). Session 36's seven
study jobs under CUDA MPS with Warp ran out of memory at their first program; in session 37 the
probe without the env step passed under MPS while the jobs then failed at their first training
programs, hence the env step.

  python3 tools/device/share_probe.py <k> <N> [hold_s] [envs]
"""

import os
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def apply_share(parallel: int) -> None:
  """Sets run_sweep's memory share of one of `parallel` jobs where ours has none."""
  sys.path.insert(0, os.path.join(ROOT, "experiments"))
  import run_sweep  # pylint: disable=import-outside-toplevel
  if not any(k in os.environ for k in ("XLA_PYTHON_CLIENT_MEM_FRACTION",
                                       "XLA_PYTHON_CLIENT_PREALLOCATE")):
    os.environ.update(run_sweep.memory_share(parallel))


def step_envs(envs: int) -> None:
  """Resets and steps `envs` lift envs once, as a study job's first programs do."""
  import jax  # pylint: disable=import-outside-toplevel
  import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
  from repmatters import sim  # pylint: disable=import-outside-toplevel
  env = sim.make_env("lift")
  state = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), envs))
  actions = jnp.zeros((envs, env.action_size), jnp.float32)
  state = jax.jit(jax.vmap(env.step))(state, actions)
  jax.block_until_ready(state.reward)


def main(index: str, parallel: int = 1, hold_s: float = 0.0, envs: int = 256) -> int:
  """Probe `index` of `parallel`; keeps its memory `hold_s` seconds more, so the N overlap."""
  started = time.time()
  try:
    apply_share(parallel)
    setting = ", ".join("%s=%s" % (k[len("XLA_PYTHON_CLIENT_"):], os.environ[k])
                        for k in ("XLA_PYTHON_CLIENT_MEM_FRACTION",
                                  "XLA_PYTHON_CLIENT_PREALLOCATE") if k in os.environ)
    import jax  # pylint: disable=import-outside-toplevel
    import jax.numpy as jnp  # pylint: disable=import-outside-toplevel
    import repmatters.sim  # pylint: disable=import-outside-toplevel,unused-import
    held = jnp.ones((64, 1024, 1024), jnp.float32).block_until_ready()  # 256 MiB
    # A fused matmul, which XLA autotunes on a GPU (session 36's second failure came there:
    # "No candidates could be compiled").
    x = jnp.ones((512, 256), jnp.float32)
    jax.jit(lambda a, b: jnp.tanh(a @ b.T) * 2.0)(x, x).block_until_ready()
    if envs:
      step_envs(envs)
    stats = jax.devices()[0].memory_stats() or {}
    limit, peak = stats.get("bytes_limit"), stats.get("peak_bytes_in_use")
    got = ("XLA pool %.2f GiB, peak %.2f GiB" % (limit / 2**30, (peak or 0) / 2**30)
           if limit else "no pool (%s)" % jax.devices()[0].platform)
    print("probe %s ok: %s (%s), %d envs stepped, %.0f s, %d bytes held"
          % (index, got, setting or "XLA defaults", envs, time.time() - started, held.nbytes),
          flush=True)
    time.sleep(hold_s)
    return 0
  except Exception as e:  # pylint: disable=broad-except
    lines = [line for line in str(e).splitlines() if line.strip()] or [type(e).__name__]
    print("probe %s FAILED after %.0f s: %s: %s" % (index, time.time() - started,
                                                    type(e).__name__, lines[0][:300]), flush=True)
    return 1


if __name__ == "__main__":
  args = sys.argv[1:]
  sys.exit(main(args[0] if args else "0", int(args[1]) if len(args) > 1 else 1,
                float(args[2]) if len(args) > 2 else 0.0, int(args[3]) if len(args) > 3 else 256))
