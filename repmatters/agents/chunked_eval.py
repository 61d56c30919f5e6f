"""Evaluation in calls of at most N envs: the CPU workaround for a deadlock in jaxlib's LAPACK.

On the CPU backend MJX's batched Cholesky (`jax.scipy.linalg.cho_factor` in its constraint solver
and mass-matrix factorisation) runs as jaxlib's `lapack_spotrf_ffi`, which splits a large batch
over XLA's intra-op thread pool (`jax::ParallelBatchMap`) and blocks its worker until the pieces
are done. When every worker of the pool is inside such a call, none is left to run the pieces:
on a 2-core machine (jax 0.10.2) a 64-env scheduled evaluation stopped for good after about a
minute, both `tf_XLAEigen` workers waiting in `BlockingCounter::Wait` under
`CholeskyFactorization` (gdb, 2026-12-17), while 16 envs per call never did. So on the CPU the
episodes run as several calls of at most `CPU_MAX_ENVS` envs, one after another, and the results
are pooled; on the GPU the whole batch stays one call.

Since 2026-12-19 importing `repmatters` also widens XLA's CPU intra-op pool to 8 workers on
smaller machines (`repmatters.cpu_flags`), which lets such batches finish in any program (a
64-env rollout, a 256-env benchmark); the calls stay bounded here too, for a pool set narrower
by hand (NPROC) and for the results measured before.
"""

import logging
import time
from typing import Any, Callable, Dict, List, Sequence

import jax
import numpy as np

CPU_MAX_ENVS = 16
# Per-task means over envs (the leading axes, a population's member axis included, are kept).
_MEANS = ("returns", "success", "success_any", "success_tail", "final_main_reward",
          "success_by_step")
_CHUNK_SALT = 1 << 30  # chunk i > 0 takes fold_in(key, salt + i), no env's reset key


def resolve_max_envs(max_envs: int = 0) -> int:
  """Envs per evaluation call: 0 -> CPU_MAX_ENVS on the CPU backend, else unlimited (0 back);
  a positive value is kept; a negative one means unlimited everywhere."""
  if max_envs > 0:
    return max_envs
  if max_envs == 0 and jax.default_backend() == "cpu":
    return CPU_MAX_ENVS
  return 0


def _chunk_key(key: jax.Array, i: int) -> jax.Array:
  if i == 0:
    return key
  if key.ndim == 1:
    return jax.random.fold_in(key, _CHUNK_SALT + i)
  return jax.vmap(lambda k: jax.random.fold_in(k, _CHUNK_SALT + i))(key)   # population [P, 2]


def chunk_sizes(num_envs_per_task: int, rows: int, max_envs: int) -> List[int]:
  """Envs per task of each call, so that rows x envs <= max_envs (0: one call)."""
  if num_envs_per_task < 1:
    raise ValueError("num_envs_per_task must be >= 1, got %d" % num_envs_per_task)
  if max_envs <= 0:
    return [num_envs_per_task]
  per_call = max(1, max_envs // max(1, rows))
  full, rest = divmod(num_envs_per_task, per_call)
  return [per_call] * full + ([rest] if rest else [])


def call_sizes(num_envs_per_task: int, tasks: Sequence[int], max_envs: int = 0,
               unscheduled_too: bool = False) -> List[int]:
  """Envs per task of each call of `evaluate_in_chunks` with these arguments."""
  rows = len(tasks) * (2 if unscheduled_too else 1)
  return chunk_sizes(num_envs_per_task, rows, resolve_max_envs(max_envs))


def _pooled_trace(traces: Sequence[Dict[str, Any]], rows: int) -> Dict[str, np.ndarray]:
  """Calls' traces [T, rows n_i, ..] (task-major) -> [T, rows sum(n_i), ..], still task-major:
  each task's traced envs in call order."""
  out = {}
  for k in traces[0]:
    leaves = [np.asarray(t[k]) for t in traces]
    split = [x.reshape((x.shape[0], rows, -1) + x.shape[2:]) for x in leaves]
    joined = np.concatenate(split, axis=2)
    out[k] = joined.reshape((joined.shape[0], -1) + joined.shape[3:])
  return out


def pool(parts: Sequence[Dict[str, Any]], sizes: Sequence[int], rows: int = 1) -> Dict[str, Any]:
  """Results of several calls (numpy leaves) -> the results of one call over all their envs:
  per-task means weighted by each call's envs, the per-env 'intentions' [.., E, H] concatenated
  in call order, the traces [T, rows n, ..] per task (`rows` evaluated rows, task-major),
  'frames' of the first call."""
  if len(parts) == 1:
    return dict(parts[0])
  total = float(sum(sizes))
  out = dict(parts[0])
  for k in _MEANS:
    if k in out:
      out[k] = sum(np.asarray(p[k], np.float64) * n for p, n in zip(parts, sizes)) / total
      out[k] = out[k].astype(np.asarray(parts[0][k]).dtype)
  if "intentions" in out:
    out["intentions"] = np.concatenate([np.asarray(p["intentions"]) for p in parts], axis=-2)
  traces = [p["trace"] for p in parts if p.get("trace") is not None]
  if traces:
    out["trace"] = _pooled_trace(traces, rows)
  return out


def evaluate_in_chunks(evaluate: Callable[..., Dict[str, Any]], policy_params: Any,
                       normalizer: Any, key: jax.Array, num_envs_per_task: int,
                       tasks: Sequence[int], max_envs: int = 0, trace_envs: int = 0,
                       unscheduled_too: bool = False, **kwargs) -> Dict[str, Any]:
  """`evaluate(policy_params, normalizer, key, num_envs_per_task=..., tasks=..., **kwargs)`
  (Trainer.evaluate) in calls of at most `resolve_max_envs(max_envs)` envs; numpy results as
  one call over `num_envs_per_task` envs per task would give. The first call keeps `key`, so a
  batch that fits one call gives exactly what `evaluate` gives."""
  rows = len(tasks) * (2 if unscheduled_too else 1)
  sizes = call_sizes(num_envs_per_task, tasks, max_envs, unscheduled_too)
  if len(sizes) > 1:
    logging.info("evaluating %d envs per task in %d calls of at most %d envs (%s backend: see "
                 "repmatters/agents/chunked_eval.py)", num_envs_per_task, len(sizes),
                 sizes[0] * rows, jax.default_backend())
  if unscheduled_too:
    kwargs["unscheduled_too"] = True
  parts, done = [], 0
  for i, n in enumerate(sizes):
    extra = dict(kwargs)
    traced = min(max(trace_envs - done, 0), n)
    if traced:
      extra["trace_envs"] = traced
    if i > 0:
      extra.pop("record_frames", None)   # frames of the first call's first env only
    started = time.time()
    parts.append(jax.device_get(evaluate(policy_params, normalizer, _chunk_key(key, i),
                                         num_envs_per_task=n, tasks=tuple(tasks), **extra)))
    done += n
    if len(sizes) > 1:  # progress: on a CPU each call takes a minute or more
      logging.info("evaluation call %d of %d done in %.0f s (%d of %d envs per task)", i + 1,
                   len(sizes), time.time() - started, done, num_envs_per_task)
  return pool(parts, sizes, rows)
