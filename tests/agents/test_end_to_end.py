"""The binaries end to end on CPU: train, checkpoint, resume after a stop, evaluate (+ GIF)."""

import csv
import json
import os
import subprocess
import sys

from tests.experiments._load import load

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
TINY = ["--task=point_mass", "--num_envs=8", "--scheduler=sacq_improved", "--progress=false",
        "--override=policy_torso_size=16", "--override=policy_head_size=16",
        "--override=critic_torso_size=16", "--override=critic_head_size=16",
        "--override=batch_size=8", "--override=num_samples=4", "--override=unroll_length=8",
        "--override=iterations_per_chunk=4", "--override=updates_per_iteration=2",
        "--override=min_replay_steps=128", "--override=replay_capacity=2048",
        "--override=switch_every=4", "--override=eval_envs=4", "--episode_length=16"]


def _run(args, cache_dir):
  env = dict(os.environ)
  env["JAX_COMPILATION_CACHE_DIR"] = str(cache_dir)  # the resumed run reuses the compiled chunk
  env["JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS"] = "0"
  env["JAX_PLATFORMS"] = "cpu"
  proc = subprocess.run([sys.executable] + args, cwd=ROOT, env=env, capture_output=True,
                        text=True, timeout=300)
  assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
  return proc.stdout, proc.stderr


def _csv_steps(workdir):
  with open(os.path.join(workdir, "episodes.csv")) as f:
    rows = list(csv.DictReader(f))
  return [int(r["env_steps"]) for r in rows], rows


def test_train_checkpoint_resume_evaluate(tmp_path):
  workdir = str(tmp_path / "run")
  cache = tmp_path / "jax_cache"
  steps_per_chunk = 8 * 8 * 4
  # A first run that stops (as an interrupted job would) after one chunk.
  _run(["experiments/train_agent.py", "--workdir=" + workdir, "--total_env_steps=%d" %
        (3 * steps_per_chunk), "--stop_after_s=0.001"] + TINY, cache)
  ckpts = os.listdir(os.path.join(workdir, "checkpoints"))
  assert ckpts == [str(steps_per_chunk)], ckpts
  first_steps, _ = _csv_steps(workdir)
  assert first_steps == [steps_per_chunk]
  assert os.listdir(os.path.join(workdir, "tb"))

  # Resume to the end.
  out, err = _run(["experiments/train_agent.py", "--workdir=" + workdir, "--total_env_steps=%d" %
                   (3 * steps_per_chunk), "--eval_every_chunks=1"] + TINY, cache)
  assert "resumed from %s at %d env steps" % (workdir, steps_per_chunk) in err
  ckpts = sorted(int(c) for c in os.listdir(os.path.join(workdir, "checkpoints")))
  assert ckpts == [steps_per_chunk, 3 * steps_per_chunk], ckpts
  steps, rows = _csv_steps(workdir)
  assert steps == [steps_per_chunk, 2 * steps_per_chunk, 3 * steps_per_chunk]
  # Wall-clock continues across the restart; returns of every task are logged.
  assert float(rows[-1]["wall_clock_s"]) > float(rows[0]["wall_clock_s"])
  assert {"return_near", "return_right", "return_reach", "success"} <= set(rows[0])
  # chunks.csv: throughput of every chunk, greedy evaluation where it ran (the resumed chunks).
  with open(os.path.join(workdir, "chunks.csv")) as f:
    chunk_rows = list(csv.DictReader(f))
  assert [int(r["env_steps"]) for r in chunk_rows] == steps
  assert all(float(r["perf/env_steps_per_s"]) > 0 for r in chunk_rows)
  assert chunk_rows[0]["eval/success"] == ""
  assert all(0.0 <= float(r["eval/success"]) <= 1.0 for r in chunk_rows[1:])
  assert all(0.0 <= float(r["eval/scheduled_success"]) <= 1.0 for r in chunk_rows[1:])
  # Read as run_sweep reads it: the last JSON block (mujoco 4.0.1's mjx prints "Failed to import
  # warp" to stdout where warp-lang is missing).
  summary = load("run_sweep").last_summary(out)
  assert summary["env_steps"] == 3 * steps_per_chunk
  assert summary["num_updates"] > 0

  # Evaluate the newest checkpoint, with a GIF of the main task's cameras.
  gif = str(tmp_path / "rollout.gif")
  out_json = str(tmp_path / "eval.json")
  _run(["experiments/evaluate.py", "--workdir=" + workdir, "--num_envs=4", "--gif=" + gif,
        "--output=" + out_json], cache)
  with open(out_json) as f:
    result = json.load(f)
  assert result["env_steps"] == 3 * steps_per_chunk
  assert result["main_task"] == "reach"
  assert set(result["tasks"]) == {"near", "right", "reach"}
  assert 0.0 <= result["success_rate"] <= 1.0
  for task in result["tasks"].values():
    assert set(task) == {"return", "returns_all_tasks", "success", "success_any", "success_tail",
                         "final_main_reward", "success_by_step"}
    assert len(task["success_by_step"]) == 16   # the episode's steps
    assert task["success_by_step"][-1] == task["success"]
  assert os.path.getsize(gif) > 0

  # The same checkpoint run as SAC-Q acts: intentions from its table, one sequence per env;
  # its GIF at another size (the policy sees no images, so the view may change).
  plot = str(tmp_path / "success_by_step.png")
  big_gif = str(tmp_path / "rollout_24px.gif")
  _run(["experiments/evaluate.py", "--workdir=" + workdir, "--num_envs=4", "--scheduled",
        "--output=" + out_json, "--plot=" + plot, "--gif=" + big_gif, "--gif_image_size=24"],
       cache)
  with open(out_json) as f:
    result = json.load(f)
  assert result["intentions"] == "scheduled" and set(result["tasks"]) == {"reach"}
  assert os.path.getsize(plot) > 0
  from PIL import Image  # pylint: disable=import-outside-toplevel
  with Image.open(big_gif) as im:
    assert im.size == (24, 24) and im.n_frames == 16
  assert sum(result["scheduled_sequences"].values()) == 4
  for sequence in result["scheduled_sequences"]:
    assert len(sequence.split(" > ")) == 4  # 16 steps in segments of 4

  # What the improved SAC-Q scheduler learned, read back from the checkpoint.
  table_json = str(tmp_path / "scheduler_table.json")
  out, _ = _run(["experiments/scheduler_table.py", "--workdir=" + workdir,
                 "--output=" + table_json], cache)
  with open(table_json) as f:
    table = json.load(f)
  assert table["env_steps"] == 3 * steps_per_chunk and table["scheduler"] == "sacq_improved"
  assert table["segments"] == 4 and set(table["per_task"]) == {"near", "right", "reach"}
  assert sum(table["running_sequences"].values()) == 8  # one sequence per acting env
  for row in table["rows"]:
    assert row["best_next"] == next(iter(row["values"]))
    assert len(row["prefix"]) == row["segment"]
  assert "sequences running now" in out
