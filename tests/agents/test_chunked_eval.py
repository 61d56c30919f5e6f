"""Evaluation in calls of at most N envs (the CPU deadlock workaround) pools like one call."""

import logging

import jax
import numpy as np
import pytest

from repmatters.agents import chunked_eval


def _fake_evaluate(calls):
  """A Trainer.evaluate stand-in: per-env values from the key, reduced as evaluate reduces."""
  def evaluate(params, norm, key, num_envs_per_task, tasks, trace_envs=0, record_frames=False,
               unscheduled_too=False, q_table=None):
    calls.append({"n": num_envs_per_task, "key": np.asarray(key), "trace_envs": trace_envs,
                  "record_frames": record_frames, "unscheduled_too": unscheduled_too})
    rows = len(tasks) * (2 if unscheduled_too else 1)
    k = key if key.ndim == 1 else key[0]
    per_env = np.asarray(jax.random.uniform(k, (rows, num_envs_per_task)))     # [T, E]
    out = {"tasks": np.asarray(tasks * (2 if unscheduled_too else 1)),
           "success": per_env.mean(1), "success_any": per_env.max(1) * np.ones(rows),
           "success_tail": per_env.mean(1), "final_main_reward": per_env.mean(1),
           "returns": np.repeat(per_env.mean(1)[:, None], 3, 1),               # [T, K]
           "success_by_step": np.repeat(per_env.mean(1)[:, None], 5, 1),       # [T, L]
           "intentions": np.arange(num_envs_per_task * 2).reshape(-1, 2) + 100 * len(calls)}
    if trace_envs:  # task-major columns: row r's traced envs hold 10 r + the call's number
      row_of = np.repeat(np.arange(rows), trace_envs)
      out["trace"] = {"tcp_z": np.ones((5, rows * trace_envs)) * (10 * row_of + len(calls)),
                      "action": np.zeros((5, rows * trace_envs, 4))}
    if record_frames:
      out["frames"] = np.zeros((5, 1, 2, 2, 3), np.uint8)
    return out
  return evaluate


def test_chunk_sizes():
  assert chunked_eval.chunk_sizes(64, 1, 16) == [16, 16, 16, 16]
  assert chunked_eval.chunk_sizes(64, 2, 16) == [8] * 8
  assert chunked_eval.chunk_sizes(20, 3, 16) == [5, 5, 5, 5]
  assert chunked_eval.chunk_sizes(21, 1, 16) == [16, 5]
  assert chunked_eval.chunk_sizes(64, 1, 0) == [64]
  assert chunked_eval.chunk_sizes(3, 40, 16) == [1, 1, 1]   # at least one env per call
  with pytest.raises(ValueError, match="num_envs_per_task"):
    chunked_eval.chunk_sizes(0, 1, 16)
  assert chunked_eval.call_sizes(64, (2,), 16, unscheduled_too=True) == [8] * 8
  assert chunked_eval.call_sizes(20, (0, 1, 2), 16) == [5, 5, 5, 5]


def test_resolve_max_envs_on_cpu():
  assert jax.default_backend() == "cpu"
  assert chunked_eval.resolve_max_envs(0) == chunked_eval.CPU_MAX_ENVS
  assert chunked_eval.resolve_max_envs(40) == 40
  assert chunked_eval.resolve_max_envs(-1) == 0


def test_one_call_when_it_fits_keeps_the_key():
  calls = []
  key = jax.random.PRNGKey(3)
  out = chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None, key, 16, tasks=(2,))
  assert len(calls) == 1 and calls[0]["n"] == 16
  np.testing.assert_array_equal(calls[0]["key"], np.asarray(key))
  want = _fake_evaluate([])(None, None, key, 16, (2,))
  np.testing.assert_allclose(out["success"], want["success"], rtol=1e-6)


def test_chunks_pool_as_one_batch():
  calls = []
  key = jax.random.PRNGKey(0)
  out = chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None, key, 21, tasks=(1,),
                                        max_envs=16, trace_envs=18, record_frames=True)
  assert [c["n"] for c in calls] == [16, 5]
  assert [c["trace_envs"] for c in calls] == [16, 2]
  assert [c["record_frames"] for c in calls] == [True, False]
  np.testing.assert_array_equal(calls[0]["key"], np.asarray(key))
  assert not np.array_equal(calls[1]["key"], calls[0]["key"])   # fresh episodes per call
  # Per-env success of both calls, pooled: the mean over all 21 envs.
  envs = np.concatenate([np.asarray(jax.random.uniform(c["key"], (1, c["n"])))[0]
                         for c in calls])
  np.testing.assert_allclose(out["success"], [envs.mean()], rtol=1e-5)
  np.testing.assert_allclose(out["returns"], [[envs.mean()] * 3], rtol=1e-5)
  assert out["success_by_step"].shape == (1, 5)
  assert out["intentions"].shape == (21, 2)
  assert out["trace"]["tcp_z"].shape == (5, 18)
  np.testing.assert_array_equal(out["trace"]["tcp_z"][0], [1] * 16 + [2] * 2)
  assert out["trace"]["action"].shape == (5, 18, 4)
  assert out["frames"].shape == (5, 1, 2, 2, 3)


def test_traces_pool_per_task():
  """Each listed task's traced envs stay together, in call order (evaluate's task-major
  columns), however the envs split into calls."""
  calls = []
  out = chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None,
                                        jax.random.PRNGKey(3), 21, tasks=(0, 2), max_envs=16,
                                        trace_envs=18)
  assert [c["n"] for c in calls] == [8, 8, 5]
  assert [c["trace_envs"] for c in calls] == [8, 8, 2]
  per_task = [1] * 8 + [2] * 8 + [3] * 2
  np.testing.assert_array_equal(out["trace"]["tcp_z"][0], per_task + [10 + c for c in per_task])
  assert out["trace"]["action"].shape == (5, 36, 4)


def test_unscheduled_rows_count_toward_the_limit():
  calls = []
  chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None, jax.random.PRNGKey(1), 64,
                                  tasks=(2,), max_envs=16, unscheduled_too=True, q_table=None)
  assert [c["n"] for c in calls] == [8] * 8 and all(c["unscheduled_too"] for c in calls)


def test_population_keys_get_a_key_per_member_and_call():
  calls = []
  keys = jax.random.split(jax.random.PRNGKey(2), 3)   # [P, 2]
  chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None, keys, 32, tasks=(0,),
                                  max_envs=16)
  assert calls[1]["key"].shape == (3, 2)
  assert len({tuple(k) for k in calls[1]["key"]}) == 3


def test_several_calls_log_their_progress(caplog):
  calls = []
  with caplog.at_level(logging.INFO):
    chunked_eval.evaluate_in_chunks(_fake_evaluate(calls), None, None, jax.random.PRNGKey(2),
                                    21, tasks=(1,), max_envs=16)
  progress = [r.getMessage() for r in caplog.records if "evaluation call" in r.getMessage()]
  assert len(progress) == 2
  assert progress[0].startswith("evaluation call 1 of 2 done in ")
  assert progress[0].endswith("(16 of 21 envs per task)")
  assert progress[1].endswith("(21 of 21 envs per task)")
  caplog.clear()
  with caplog.at_level(logging.INFO):   # one call: nothing to count
    chunked_eval.evaluate_in_chunks(_fake_evaluate([]), None, None, jax.random.PRNGKey(2), 8,
                                    tasks=(1,), max_envs=16)
  assert not [r for r in caplog.records if "evaluation call" in r.getMessage()]
