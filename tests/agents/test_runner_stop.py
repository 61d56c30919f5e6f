"""run_training with --stop_after_s: a due evaluation never costs the chunk before it, and no
chunk starts that would end past the stop."""

import csv
import dataclasses
import os
import signal
import time
import types

from repmatters.agents import experiment
from repmatters.agents import runner
from tests.agents.test_warm_start import SPEC_OVERRIDES

SPEC = experiment.Spec(task="point_mass", num_envs=8, scheduler="sacq_improved", episode_length=8,
                       overrides=SPEC_OVERRIDES + ["eval_envs=4"])
PER_CHUNK = 8 * 4 * 4


def _steps(workdir):
  return sorted(int(c) for c in os.listdir(os.path.join(workdir, runner.CHECKPOINT_DIR)))


def _chunk_rows(workdir):
  with open(os.path.join(workdir, "chunks.csv")) as f:
    return list(csv.DictReader(f))


def test_a_stopping_run_saves_before_each_evaluation(tmp_path):
  workdir = str(tmp_path / "run")
  out = runner.run_training(SPEC, workdir, 3 * PER_CHUNK, checkpoint_every_s=1e9,
                            stop_after_s=1e9, eval_every_chunks=2, progress=False)
  assert out["env_steps"] == 3 * PER_CHUNK
  # Chunk 2 saved before its evaluation, chunk 3 at the end; without a stop time only the end.
  assert _steps(workdir) == [2 * PER_CHUNK, 3 * PER_CHUNK]
  rows = _chunk_rows(workdir)
  assert [r["eval/success"] != "" for r in rows] == [False, True, False]
  plain = str(tmp_path / "plain")
  runner.run_training(SPEC, plain, 3 * PER_CHUNK, checkpoint_every_s=1e9, eval_every_chunks=2,
                      progress=False)
  assert _steps(plain) == [3 * PER_CHUNK]


def test_evaluations_start_at_eval_from_env_steps(tmp_path):
  workdir = str(tmp_path / "run")
  runner.run_training(SPEC, workdir, 3 * PER_CHUNK, checkpoint_every_s=1e9, eval_every_chunks=1,
                      eval_from_env_steps=2 * PER_CHUNK, progress=False)
  assert [r["eval/success"] != "" for r in _chunk_rows(workdir)] == [False, True, True]


def test_a_run_past_its_stop_skips_the_due_evaluation_and_stops(tmp_path):
  workdir = str(tmp_path / "run")
  out = runner.run_training(SPEC, workdir, 3 * PER_CHUNK, stop_after_s=0.001,
                            eval_every_chunks=1, progress=False)
  assert out["chunks_run"] == 1 and out["env_steps"] == PER_CHUNK
  assert _steps(workdir) == [PER_CHUNK]
  assert _chunk_rows(workdir)[0]["eval/success"] == ""


def test_the_stop_clock_counts_from_launch(tmp_path, monkeypatch):
  # A cold machine spends minutes building the env before the first chunk: those count. The
  # build here takes 100 s on a shifted clock, past a 50 s stop, so one chunk runs, not three.
  shift = [0.0]
  monkeypatch.setattr(runner, "time", types.SimpleNamespace(time=lambda: time.time() + shift[0]))
  build = experiment.build

  def slow_build(*args, **kwargs):
    shift[0] += 100.0
    return build(*args, **kwargs)

  monkeypatch.setattr(experiment, "build", slow_build)
  out = runner.run_training(SPEC, str(tmp_path / "run"), 3 * PER_CHUNK, stop_after_s=50.0,
                            progress=False)
  assert out["chunks_run"] == 1 and out["env_steps"] == PER_CHUNK


def _chunks_that_take(seconds, shift, monkeypatch):
  """Each chunk takes `seconds` more on runner's clock (shifted by shift[0])."""
  monkeypatch.setattr(runner, "time", types.SimpleNamespace(time=lambda: time.time() + shift[0]))
  make_train = runner.train_lib.make_train

  def make_slow_train(*args, **kwargs):
    trainer = make_train(*args, **kwargs)
    chunk = trainer.chunk

    def slow_chunk(state):
      shift[0] += seconds
      return chunk(state)

    return dataclasses.replace(trainer, chunk=slow_chunk)

  monkeypatch.setattr(runner.train_lib, "make_train", make_slow_train)


def test_a_run_stops_before_a_chunk_that_would_end_past_its_stop(tmp_path, monkeypatch, caplog):
  # Chunks of 1,000 s against a 3,500 s stop: the third ends at about 3,000 s and the fourth
  # would end at 4,000, so the run stops after three (the plain check would run a fourth,
  # ending 500 s late). The real seconds of the CPU build and compile are far below 500.
  shift = [0.0]
  _chunks_that_take(1000.0, shift, monkeypatch)
  workdir = str(tmp_path / "run")
  with caplog.at_level("INFO"):
    out = runner.run_training(SPEC, workdir, 6 * PER_CHUNK, checkpoint_every_s=1e9,
                              stop_after_s=3500.0, progress=False)
  assert out["chunks_run"] == 3 and out["env_steps"] == 3 * PER_CHUNK
  assert _steps(workdir) == [3 * PER_CHUNK]
  assert "(the next chunk, about 1000 s, would end past the 3500 s stop)" in caplog.text
  # Resumed with room for the rest, the run goes on and stops at its budget as ever.
  shift[0] = 0.0
  again = runner.run_training(SPEC, workdir, 4 * PER_CHUNK, stop_after_s=1e6, progress=False)
  assert again["env_steps"] == 4 * PER_CHUNK


def test_ctrl_c_saves_the_chunk_under_way_and_stops(tmp_path, monkeypatch):
  # The signal arrives while the first chunk runs; the run keeps that chunk, skips the due
  # evaluation, saves and says why it stopped. A rerun resumes from the saved chunk.
  make_train = runner.train_lib.make_train
  sent = []

  def make_train_that_is_interrupted(*args, **kwargs):
    trainer = make_train(*args, **kwargs)
    chunk = trainer.chunk

    def chunk_and_ctrl_c(state):
      out = chunk(state)
      if not sent:
        sent.append(True)
        os.kill(os.getpid(), signal.SIGINT)
      return out

    return dataclasses.replace(trainer, chunk=chunk_and_ctrl_c)

  monkeypatch.setattr(runner.train_lib, "make_train", make_train_that_is_interrupted)
  workdir = str(tmp_path / "run")
  before = signal.getsignal(signal.SIGINT)  # (SIG_IGN where pytest started in the background)
  out = runner.run_training(SPEC, workdir, 3 * PER_CHUNK, checkpoint_every_s=1e9,
                            eval_every_chunks=1, progress=False)
  assert out["stopped_by"] == "SIGINT"
  assert out["chunks_run"] == 1 and out["env_steps"] == PER_CHUNK
  assert _steps(workdir) == [PER_CHUNK]
  assert _chunk_rows(workdir)[0]["eval/success"] == ""
  assert signal.getsignal(signal.SIGINT) is before  # the handler is given back
  monkeypatch.undo()
  again = runner.run_training(SPEC, workdir, 2 * PER_CHUNK, progress=False)
  assert again["env_steps"] == 2 * PER_CHUNK and "stopped_by" not in again


def test_stop_at_success_stops_at_the_first_evaluation_that_reaches_it(tmp_path, monkeypatch):
  # The scheduled evaluation (sacq_improved) reads 0.25 then 0.75: a 0.5 bar stops the run
  # after the second evaluation, saved; the summary says when it got there.
  results = iter([0.25, 0.75, 1.0])
  summary_of = runner.evaluation_summary

  def scripted(*args, **kwargs):
    ev = dict(summary_of(*args, **kwargs))
    ev["success_rate"] = next(results) if len(calls) % 2 == 0 else 0.0  # scheduled row first
    calls.append(ev["success_rate"])
    return ev

  calls = []
  monkeypatch.setattr(runner, "evaluation_summary", scripted)
  workdir = str(tmp_path / "run")
  out = runner.run_training(SPEC, workdir, 5 * PER_CHUNK, checkpoint_every_s=1e9,
                            eval_every_chunks=1, progress=False, stop_at_success=0.5)
  assert out["chunks_run"] == 2 and out["env_steps"] == 2 * PER_CHUNK
  assert out["reached_success"] == 0.75 and 0 < out["reached_after_s"] < 600
  assert _steps(workdir) == [2 * PER_CHUNK]
  assert [float(r["eval/scheduled_success"]) for r in _chunk_rows(workdir)] == [0.25, 0.75]
