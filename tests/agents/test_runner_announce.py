"""run_training's start lines: what trains where, and a warning for a long run on the CPU."""

import logging
import types

import jax

from repmatters.agents import experiment
from repmatters.agents import runner


def _announce(caplog, total, start=0):
  spec = experiment.Spec(task="lift", num_envs=8)
  trainer = types.SimpleNamespace(task_names=("reach_green", "grasp", "lift_green"))
  caplog.clear()
  with caplog.at_level(logging.INFO):
    runner._announce(spec, ["/tmp/w"], trainer, "jax", env_steps=start,
                     total_env_steps=total, num_devices=1)
  return [(r.levelno, r.getMessage()) for r in caplog.records]


def test_announce_says_what_trains_and_warns_on_long_cpu_runs(caplog):
  assert jax.default_backend() == "cpu"
  lines = _announce(caplog, total=4096)
  assert lines[0][0] == logging.INFO
  assert ("training lift from state inputs (handcrafted aux tasks, 3 tasks, scheduler "
          "sacq_improved) with 8 envs on 1 cpu device(s), jax physics: env steps 0 -> 4096; "
          "workdir /tmp/w") == lines[0][1]
  assert "compiling" in lines[1][1] and len(lines) == 2
  long_run = _announce(caplog, total=10_000_000)
  assert [level for level, _ in long_run] == [logging.INFO, logging.WARNING, logging.INFO]
  assert "10000000 env steps will take many hours" in long_run[1][1]
  # resumed close to the end: what is left decides, and a finished run compiles nothing
  assert len(_announce(caplog, total=10_000_000, start=9_500_000)) == 2
  assert len(_announce(caplog, total=4096, start=4096)) == 1
