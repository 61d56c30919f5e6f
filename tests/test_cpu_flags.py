"""repmatters.cpu_flags: the CPU settings made before jax starts its backend."""

import os
import subprocess
import sys
import textwrap

from repmatters import cpu_flags

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_thread_pool_is_widened_only_on_small_machines_and_never_over_a_choice(monkeypatch):
  monkeypatch.delenv("NPROC", raising=False)
  monkeypatch.setattr(cpu_flags, "schedulable_cores", lambda: 2)
  cpu_flags.set_cpu_thread_pool()
  assert os.environ["NPROC"] == str(cpu_flags.MIN_INTRA_OP_THREADS)
  monkeypatch.setenv("NPROC", "3")
  cpu_flags.set_cpu_thread_pool()
  assert os.environ["NPROC"] == "3"
  monkeypatch.delenv("NPROC")
  monkeypatch.setattr(cpu_flags, "schedulable_cores", lambda: cpu_flags.MIN_INTRA_OP_THREADS)
  cpu_flags.set_cpu_thread_pool()
  assert "NPROC" not in os.environ


def test_a_64_env_mjx_batch_finishes_on_the_cpu():
  """On 2 cores a 64-env batch stopped for good in jaxlib's batched Cholesky (all intra-op
  workers waiting on each other) before cpu_flags widened the pool; a hang fails at the timeout."""
  code = textwrap.dedent("""
      import repmatters, jax, jax.numpy as jnp
      from repmatters import sim
      batched = sim.BatchEnv(sim.make_env("lift", impl="jax"), 64)
      state = jax.jit(batched.reset)(jax.random.PRNGKey(0))
      step = jax.jit(batched.step)
      for _ in range(3):
        state = step(state, jnp.zeros((64, batched.env.action_size)))
      print("finite", bool(jnp.all(jnp.isfinite(state.data.qpos))))
  """)
  env = dict(os.environ)
  env.pop("NPROC", None)
  env["PYTHONPATH"] = REPO + os.pathsep + env.get("PYTHONPATH", "")
  out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                       timeout=400, check=False)
  assert out.returncode == 0, out.stderr[-3000:]
  assert "finite True" in out.stdout
