"""Host programs behind experiments/train_agent.py and experiments/evaluate.py.

`run_training` trains in jitted chunks, logs every chunk (TensorBoard, CSV, progress bar with
env-steps/s), checkpoints with orbax every `checkpoint_every_s` seconds and at the end, and
resumes from the newest checkpoint of the workdir; with `num_devices` > 1 the envs, replay and
learner batch are sharded over that many devices (sharding.py). `run_evaluation` restores the
newest policy and runs the jitted greedy evaluation.
"""

import collections
import dataclasses
import json
import logging
import os
import time
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import jax
import jax.numpy as jnp
import numpy as np

from repmatters import stop_signals
from repmatters.agents import checkpoint as checkpoint_lib
from repmatters.agents import chunked_eval
from repmatters.agents import experiment
from repmatters.agents import population
from repmatters.agents import sharding
from repmatters.agents import train as train_lib
from repmatters.agents import warm_start as warm_start_lib
from repmatters.agents.checkpoint import Checkpointer
from repmatters.agents.logger import TrainLogger

CHECKPOINT_DIR = "checkpoints"


def _meta(trainer, spec, env_steps: int, wall_clock_s: float) -> Dict[str, Any]:
  return {
      "spec": spec.to_dict(),
      "config": trainer.config.to_dict(),
      "task_names": list(trainer.task_names),
      "main_task": trainer.inputs.main_task,
      "env_steps": env_steps,
      "wall_clock_s": wall_clock_s,
  }


def evaluation_summary(results: Dict[str, Any], task_names: Sequence[str],
                       main_task: int) -> Dict[str, Any]:
  """JSON-able per-task summary of Trainer.evaluate output."""
  out = {"tasks": {}}
  for row, task in enumerate(np.asarray(results["tasks"]).tolist()):
    name = task_names[task]
    out["tasks"][name] = {
        "return": float(results["returns"][row][task]),
        "returns_all_tasks": {n: float(v) for n, v in zip(task_names, results["returns"][row])},
        "success": float(results["success"][row]),
        "success_any": float(results["success_any"][row]),
        "success_tail": float(results["success_tail"][row]),
        "final_main_reward": float(results["final_main_reward"][row]),
        "success_by_step": [round(float(v), 4) for v in results["success_by_step"][row]],
    }
  main = task_names[main_task]
  if main in out["tasks"]:
    out["main_task"] = main
    out["success_rate"] = out["tasks"][main]["success"]
    out["success_any_rate"] = out["tasks"][main]["success_any"]
    out["main_return"] = out["tasks"][main]["return"]
    out["success_tail_rate"] = out["tasks"][main]["success_tail"]
    out["final_main_reward"] = out["tasks"][main]["final_main_reward"]
  return out


def has_checkpoint(workdir: str) -> bool:
  """Whether `workdir` holds a saved step, so that run_training resumes there: an orbax
  <step> folder under its checkpoint folder (read without creating anything; orbax's unfinished
  '<step>.orbax-checkpoint-tmp-*' folders do not count)."""
  directory = os.path.join(workdir, CHECKPOINT_DIR)
  return os.path.isdir(directory) and any(
      name.isdigit() and os.path.isdir(os.path.join(directory, name))
      for name in os.listdir(directory))


def _restore(checkpointer: Checkpointer, trainer, key) -> Tuple[Any, Dict[str, Any]]:
  """The checkpointed TrainState; if only its env state differs in structure from this
  program's (another physics backend), everything else is restored and the envs start new
  episodes (logged as a warning)."""
  abstract = jax.eval_shape(trainer.init, key)
  try:
    return checkpointer.restore(abstract)
  except Exception as err:  # pylint: disable=broad-except
    raw = checkpointer.restore_raw("state")
    stored = checkpoint_lib.leaf_paths(raw.get("env_state", {}))
    ours = checkpoint_lib.leaf_paths(abstract.env_state)
    if stored == ours:
      raise  # not an env-state mismatch: a different problem
    logging.warning("checkpoint env state differs from this program's (%d vs %d leaves; "
                    "another physics backend?): restoring learner, replay and scheduler tables, "
                    "starting new episodes (%s)", len(stored), len(ours), err)
    fresh = trainer.init(key)
    keep = checkpoint_lib.PER_ENV_FIELDS + (() if checkpointer.save_replay else (("replay",),))
    state = checkpoint_lib.graft(fresh, raw, keep)
    return state, checkpointer.read_meta()


def placed(state: Any, num_devices: int) -> Any:
  """A restored or warm-started state on the run's devices and committed there, as
  `trainer.init`'s is (train.commit), so that `trainer.chunk` compiles once: a warm start's
  leaves and a replay-less checkpoint's empty buffer are made on the host."""
  if num_devices > 1:
    return sharding.shard_state(state, sharding.make_mesh(num_devices))
  return train_lib.commit(state)


def run_training(spec: experiment.Spec, workdir: Union[str, Sequence[str]],
                 total_env_steps: int, checkpoint_every_s: float = 300.0,
                 stop_after_s: float = 0.0, eval_every_chunks: int = 0, progress: bool = True,
                 save_replay: bool = True, num_devices: Optional[int] = 1,
                 warm_start: Union[str, Sequence[str]] = "", stop_at_success: float = 0.0,
                 eval_from_env_steps: int = 0) -> Dict[str, Any]:
  """Trains (resuming if the workdir has a checkpoint); returns the last chunk summary.

  eval_every_chunks: an in-training evaluation every N chunks, once the run has reached
  eval_from_env_steps (earlier ones are skipped: a lift run from scratch scores 0 for its first
  3M steps, and each evaluation costs about 9 s on an H100, session 36).

  warm_start: a warm_start.py file (.npz) to start from when the workdir has no checkpoint
  yet (a workdir that has one resumes from it and ignores this); for a population, one file
  per member in the workdirs' order, all at the same env steps.

  stop_after_s: seconds from this call (the env's build, the restore and the first chunk's
  compile included) by which the run checkpoints and stops at the end of a chunk: after the
  first chunk, it also stops before a chunk that would end past it, judged by how long the
  last chunk of the same kind took (with its evaluation and logging; a chunk that evaluates
  and one that does not are timed apart), so a deadline shared by many jobs is kept to within
  a chunk's misestimate rather than overrun by a whole chunk.
  Ctrl-C or SIGTERM does the same (stop_signals.py; again: stop at once); the summary then
  names the signal under 'stopped_by'.

  stop_at_success: in (0, 1], stop (saved) after the first in-training evaluation whose
  main-task success at the episode's end reaches it, for every member: the scheduled
  evaluation under the SAC-Q schedulers, the greedy one under 'uniform'. The summary then has
  'reached_success' and 'reached_after_s' (seconds from this call). Needs eval_every_chunks.

  num_devices: devices to shard over (None or 0: all); 1 is the plain single-device program.
  With a list of P > 1 workdirs, seeds spec.seed .. spec.seed + P - 1 train as one population
  program (population.py, on one device) and member k logs and checkpoints in workdir k as a
  single run of its seed would, so evaluate.py, the plots and resume read each on its own; the
  summary then lists every member's under 'members'.
  """
  launched = time.time()  # the stop clock: a cold machine's build and compile count too
  workdirs = [workdir] if isinstance(workdir, str) else list(workdir)
  size = len(workdirs)
  if size == 0:
    raise ValueError("run_training needs a workdir")
  warm_starts = [w for w in ([warm_start] if isinstance(warm_start, str) else warm_start) if w]
  if warm_starts and len(warm_starts) != size:
    raise ValueError("a warm start starts one run: %d workdirs need %d warm starts, one per "
                     "member in the workdirs' order, got %d" % (size, size, len(warm_starts)))
  for path in warm_starts:
    if not os.path.isfile(path):
      raise FileNotFoundError("no warm start file %s" % path)
  if len(set(workdirs)) != size:
    raise ValueError("a population's workdirs must differ, got %s" % workdirs)
  for name, value, zero in (
      ("total_env_steps", total_env_steps, "only a checkpoint of the initial state"),
      ("stop_after_s", stop_after_s, "never stop early"),
      ("eval_every_chunks", eval_every_chunks, "no in-training evaluation"),
      ("eval_from_env_steps", eval_from_env_steps, "evaluate from the start")):
    if value < 0:
      raise ValueError("%s=%s must be >= 0 (0: %s)" % (name, value, zero))
  if not checkpoint_every_s > 0:
    raise ValueError("checkpoint_every_s=%s must be > 0" % checkpoint_every_s)
  if not 0.0 <= stop_at_success <= 1.0:
    raise ValueError("stop_at_success=%s must be in [0, 1] (0: off)" % stop_at_success)
  if eval_from_env_steps and not eval_every_chunks:
    raise ValueError("eval_from_env_steps=%d needs in-training evaluations: set "
                     "eval_every_chunks" % eval_from_env_steps)
  if stop_at_success and not eval_every_chunks:
    raise ValueError("stop_at_success=%s needs in-training evaluations: set eval_every_chunks"
                     % stop_at_success)
  if size == 1:
    sharding.resolve_num_devices(num_devices)  # more devices than there are fails here
  elif num_devices not in (None, 0, 1):
    raise ValueError("a population (%d workdirs) runs on one device, got num_devices=%d"
                     % (size, num_devices))
  experiment.check(spec)  # a bad backend or override fails before anything is written
  specs = [dataclasses.replace(spec, seed=spec.seed + k) for k in range(size)]
  have = [has_checkpoint(w) for w in workdirs]
  for k, w in enumerate(workdirs):
    stored = experiment.read_spec(w)
    if stored is not None:  # the physics backend is this launch's choice, not the workdir's
      stored = dataclasses.replace(stored, physics=spec.physics)
    if stored is not None and stored.to_dict() != specs[k].to_dict():
      if not have[k]:  # nothing to resume: this launch's spec replaces the recorded one
        logging.warning("workdir %s has no checkpoint: starting with %s (replacing %s)",
                        w, specs[k].to_dict(), stored.to_dict())
      elif size > 1:
        raise ValueError("workdir %s was started with %s, not %s: a population's members "
                         "share one spec but for the seed" % (w, stored.to_dict(),
                                                              specs[k].to_dict()))
      else:
        logging.warning("workdir %s was started with %s; resuming with that spec (ignoring %s)",
                        w, stored.to_dict(), specs[k].to_dict())
        specs[k] = stored
  # Built before the workdirs record anything: a missing representation checkpoint leaves none.
  config, env, inputs = experiment.build(specs[0])
  for w, member_spec in zip(workdirs, specs):
    experiment.write_spec(w, member_spec)
  checkpointers = [Checkpointer(os.path.join(w, CHECKPOINT_DIR), save_replay=save_replay)
                   for w in workdirs]
  if size > 1:
    num_devices = 1
    single = train_lib.make_train(config, env, inputs)
    trainer = population.make_population(single, size)
    view = population.member
    view_state = lambda tree, k: population.member_state(trainer, tree, k)
  else:
    num_devices = sharding.resolve_num_devices(num_devices)
    trainer = single = sharding.make_sharded_train(config, env, inputs, num_devices)
    view = view_state = lambda tree, k: tree
  keys = [jax.random.PRNGKey(s.seed) for s in specs]
  batch_keys = (lambda ks: ks[0]) if size == 1 else jnp.stack

  wall_offset = 0.0
  if any(have):
    if not all(have):
      raise ValueError("workdirs %s have checkpoints but %s have none: a population resumes "
                       "all its members or none" % ([w for w, h in zip(workdirs, have) if h],
                                                    [w for w, h in zip(workdirs, have) if not h]))
    restored = [_restore(c, single, key) for c, key in zip(checkpointers, keys)]
    steps = [int(s.env_steps) for s, _ in restored]
    if len(set(steps)) > 1:
      raise ValueError("the members' checkpoints are at different env steps %s (%s)"
                       % (steps, workdirs))
    state = placed(restored[0][0] if size == 1 else population.stack_states(
        trainer, [s for s, _ in restored]), num_devices)
    wall_offset = float(restored[0][1].get("wall_clock_s", 0.0))
    logging.info("resumed from %s at %d env steps", ", ".join(workdirs), steps[0])
    if warm_starts:
      logging.warning("ignoring --warm_start=%s: %s has a checkpoint and resumes from it",
                      ",".join(warm_starts), ", ".join(workdirs))
  elif warm_starts:
    states, infos = [], []
    for path, key in zip(warm_starts, keys):
      member_state, started = warm_start_lib.apply(single.init(key), path)
      if started.get("task_names") and list(started["task_names"]) != list(trainer.task_names):
        raise ValueError("warm start %s has tasks %s, this run %s" % (
            path, started["task_names"], list(trainer.task_names)))
      states.append(member_state)
      infos.append(started)
    steps = [int(s.env_steps) for s in states]
    if len(set(steps)) > 1:
      raise ValueError("the members' warm starts are at different env steps %s (%s): a "
                       "population steps its members together" % (steps, warm_starts))
    state = placed(states[0] if size == 1 else population.stack_states(trainer, states),
                   num_devices)
    wall_offset = float(infos[0].get("wall_clock_s", 0.0))
    for path, started in zip(warm_starts, infos):
      logging.info("warm start from %s (%s) at %d env steps", path, started.get("source"),
                   steps[0])
  else:
    state = trainer.init(batch_keys(keys))
  env_steps = lambda: int(view(state.env_steps, 0))
  _announce(specs[0], workdirs, trainer, getattr(env, "impl", "jax"), env_steps=env_steps(),
            total_env_steps=total_env_steps, num_devices=num_devices)
  start_time = time.time()
  elapsed = lambda: wall_offset + time.time() - start_time

  logs = [TrainLogger(w, trainer.task_names) for w in workdirs]
  bar = None
  if progress:
    from tqdm import tqdm  # pylint: disable=g-import-not-at-top
    bar = tqdm(total=total_env_steps, initial=min(env_steps(), total_env_steps),
               unit="step", unit_scale=True, dynamic_ncols=True,
               desc="%d seeds" % size if size > 1 else None)
  last_save = time.time()
  # past_stop(ahead): would the run be past its stop ahead s from now?
  past_stop = lambda ahead=0.0: bool(stop_after_s) and time.time() + ahead - launched > stop_after_s
  iteration_s: Dict[bool, float] = {}  # the last timed loop iteration's s, by whether it evaluated
  summaries: List[Dict[str, Any]] = [{"env_steps": float(env_steps())} for _ in workdirs]
  chunks = 0
  success_column = ("eval/success" if trainer.config.scheduler == "uniform"
                    else "eval/scheduled_success")   # what stop_at_success reads
  reached: Dict[str, float] = {}

  def save():
    for k, c in enumerate(checkpointers):
      c.save(env_steps(), view_state(state, k), _meta(trainer, specs[k], env_steps(), elapsed()))

  with stop_signals.StopRequest("training %s" % ", ".join(workdirs)) as stop:
    try:
      while env_steps() < total_env_steps:
        steps_before = env_steps()
        updates_before = int(view(state.learner.num_updates, 0))
        chunk_start = time.time()
        evaluated = False
        state, metrics = trainer.chunk(state)
        summaries = [train_lib.summarize_chunk(view(metrics, k), trainer.task_names)
                     for k in range(size)]
        chunk_s = time.time() - chunk_start
        chunks += 1
        if chunks == 1:
          logging.info("first chunk done in %.0f s (compile included): %d env steps", chunk_s,
                       int(summaries[0]["env_steps"]))
        rates = [{"perf/env_steps_per_s": (m["env_steps"] - steps_before) / chunk_s,
                  "perf/updates_per_s": (m["num_updates"] - updates_before) / chunk_s}
                 for m in summaries]
        saved = False
        eval_due = (bool(eval_every_chunks) and chunks % eval_every_chunks == 0
                    and stop.requested is None
                    and min(int(m["env_steps"]) for m in summaries) >= eval_from_env_steps)
        if eval_due and stop_after_s:
          # A run that must stop keeps this chunk whatever the evaluation costs (the first one
          # compiles its programs), and one already past its stop skips the evaluation
          # (evaluate.py evaluates the checkpoint).
          save()
          last_save, saved = time.time(), True
          eval_due = not past_stop()
        if eval_due:
          eval_keys = batch_keys([jax.random.fold_in(key, chunks) for key in keys])
          main = (trainer.inputs.main_task,)
          if trainer.config.scheduler == "uniform":
            results = chunked_eval.evaluate_in_chunks(
                trainer.evaluate, state.learner.policy_params, state.learner.normalizer,
                eval_keys, trainer.config.eval_envs, tasks=main)
            rows = [("eval/", 0)]
          else:  # also the agent as SAC-Q runs it (evaluate.py --scheduled), in the same batch
            results = chunked_eval.evaluate_in_chunks(
                trainer.evaluate, state.learner.policy_params, state.learner.normalizer,
                eval_keys, trainer.config.eval_envs, tasks=main,
                q_table=state.scheduler.q_table, unscheduled_too=True)
            rows = [("eval/scheduled_", 0), ("eval/", 1)]
          evaluated = True
          for k in range(size):
            member = view(results, k)
            for prefix, row in rows:
              ev = evaluation_summary(_task_row(member, row), trainer.task_names, main[0])
              rates[k].update(_eval_rates(prefix, ev))
        for k in range(size):
          logs[k].write(summaries[k], elapsed(), rates[k])
        if bar is not None:
          bar.update(int(summaries[0]["env_steps"]) - steps_before)
          postfix = {"sps": "%.0f" % rates[0]["perf/env_steps_per_s"],
                     "ups": "%.1f" % rates[0]["perf/updates_per_s"]}
          if "success" in summaries[0]:
            postfix["success"] = "/".join("%.2f" % m.get("success", 0.0) for m in summaries)
          bar.set_postfix(postfix)
        done = env_steps() >= total_env_steps
        if stop_at_success and success_column in rates[0]:
          success = min(r[success_column] for r in rates)
          if success >= stop_at_success:
            reached = {"reached_success": success, "reached_after_s": time.time() - launched}
        if chunks > 1:  # the first chunk's time is mostly its compile
          iteration_s[evaluated] = time.time() - chunk_start
        next_evaluates = bool(eval_every_chunks) and (chunks + 1) % eval_every_chunks == 0
        next_s = iteration_s.get(next_evaluates, iteration_s.get(False, 0.0))
        no_room = not done and not past_stop() and past_stop(next_s)
        out_of_time = past_stop() or no_room or stop.requested is not None or bool(reached)
        if not saved and (done or out_of_time or time.time() - last_save > checkpoint_every_s):
          save()
          last_save = time.time()
        if reached:
          logging.info("%s %.3f >= %.3f after %.0f s from launch, at %d env steps: stopping; "
                       "checkpoint saved", success_column, reached["reached_success"],
                       stop_at_success, reached["reached_after_s"], env_steps())
          break
        if out_of_time:
          logging.info("stopping after %.0f s at %d env steps%s; checkpoint saved (run it again "
                       "to resume)", time.time() - launched, env_steps(),
                       " (%s)" % stop.requested if stop.requested else
                       " (the next chunk, about %.0f s, would end past the %.0f s stop)"
                       % (next_s, stop_after_s) if no_room else "")
          break
      if chunks == 0 and checkpointers[0].latest_step() is None:
        save()
    finally:
      if bar is not None:
        bar.close()
      for log in logs:
        log.close()
      for c in checkpointers:
        c.close()
  ends = dict(reached, **({"stopped_by": stop.requested} if stop.requested else {}))
  for m in summaries:
    m["wall_clock_s"] = elapsed()
    m["chunks_run"] = chunks
    m.update(ends)
  if size == 1:
    return summaries[0]
  return dict({"members": {w: m for w, m in zip(workdirs, summaries)}, "wall_clock_s": elapsed(),
               "chunks_run": chunks, "env_steps": float(env_steps())}, **ends)


# Above this many env steps a CPU run gets a warning: the CPU runs a few hundred env steps per
# second (340 with 64 envs on 2 cores, BUILD_NOTES session 20), so 1M steps take about an hour.
CPU_WARN_ENV_STEPS = 1_000_000


def _announce(spec, workdirs, trainer, physics: str, env_steps: int, total_env_steps: int,
              num_devices: int) -> None:
  """One log line of what this launch trains, where and from which step; a warning when a
  long run is started on the CPU; a line before the first chunk, which compiles (minutes on a
  CPU, with nothing else shown meanwhile)."""
  backend = jax.default_backend()
  aux = spec.aux_tasks if spec.aux_tasks != "handcrafted" else "handcrafted aux tasks"
  logging.info(
      "training %s from %s inputs (%s, %d tasks, scheduler %s) with %d envs%s on %d %s "
      "device(s), %s physics: env steps %d -> %d; workdir %s", spec.task, spec.inputs, aux,
      len(trainer.task_names), spec.scheduler, spec.num_envs,
      " x %d seeds" % len(workdirs) if len(workdirs) > 1 else "", num_devices, backend,
      physics, env_steps, total_env_steps, ", ".join(workdirs))
  if backend == "cpu" and total_env_steps - env_steps > CPU_WARN_ENV_STEPS:
    logging.warning(
        "running on the CPU, which steps a few hundred envs per second (340 env steps/s with "
        "64 envs on 2 cores, BUILD_NOTES session 20): %d env steps will take many hours. The "
        "program is meant for a GPU; for a check on the CPU pass a small --total_env_steps "
        "(and --num_envs)", total_env_steps - env_steps)
  if env_steps < total_env_steps:
    logging.info("compiling the training program, which the first chunk includes (minutes "
                 "on a CPU)")


def _task_row(results: Dict[str, Any], row: int) -> Dict[str, Any]:
  """One row of an evaluation's task axis (its leaves [T, ...]), kept as a task axis of 1."""
  per_env = ("intentions", "frames", "trace")   # not on the task axis
  return {k: (v if k in per_env else v[row:row + 1]) for k, v in results.items()}


def _eval_rates(prefix: str, ev: Dict[str, Any]) -> Dict[str, float]:
  """The chunks.csv columns of one in-training evaluation ('eval/' greedy, 'eval/scheduled_')."""
  if prefix == "eval/":
    return {"eval/success": ev["success_rate"], "eval/main_return": ev["main_return"],
            "eval/success_any": ev["success_any_rate"],
            "eval/success_tail": ev["success_tail_rate"],
            "eval/final_main_reward": ev["final_main_reward"]}
  return {prefix + "success": ev["success_rate"], prefix + "main_return": ev["main_return"]}


def run_evaluation(workdir: str, num_envs: int = 64, all_tasks: bool = True, seed: int = 1,
                   gif_path: Optional[str] = None, output: Optional[str] = None,
                   sample_actions: bool = False, scheduled: bool = False,
                   trace_envs: int = 0,
                   env_overrides: Optional[Sequence[str]] = None,
                   max_envs_per_call: int = 0,
                   schedule: Optional[Sequence[str]] = None,
                   gif_cameras: Sequence[str] = (), gif_image_size: int = 0) -> Dict[str, Any]:
  """Greedy (or, with sample_actions, stochastic) evaluation of the newest checkpoint of a
  workdir; writes JSON (and a GIF). With `scheduled`, the main task's episodes run the
  intentions the checkpoint's SAC-Q table rates best, segment by segment (train.make_train's
  evaluate), and the JSON counts the intention sequences run. `schedule` (task names, one per
  segment; the last holds to the episode's end) runs the main task's episodes through that fixed
  plan instead, with any scheduler (what would the agent do if its scheduler chose so?).
  env_overrides (name=value) set or replace the sim settings the run trained with; the others
  stay. max_envs_per_call: envs per jitted call (0: 16 on the CPU, where larger batches
  deadlock, chunked_eval.py; all at once elsewhere; < 0: all at once everywhere).
  gif_cameras / gif_image_size: the GIF's cameras and size in place of the spec's, for a policy
  that sees no images (state inputs, handcrafted tasks), whose actions they cannot change."""
  if num_envs < 1:
    raise ValueError("num_envs=%d must be >= 1 (evaluation episodes per task)" % num_envs)
  if not 0 <= trace_envs <= num_envs:
    raise ValueError("trace_envs=%d must lie in [0, num_envs=%d]" % (trace_envs, num_envs))
  if schedule and scheduled:
    raise ValueError("give either scheduled (the learned table's plan) or a fixed schedule, "
                     "not both")
  spec = experiment.read_spec(workdir)
  if spec is None:
    raise FileNotFoundError("no %s in %s" % (experiment.SPEC_FILE, workdir))
  if env_overrides is not None:
    spec = experiment.with_env_overrides(spec, list(env_overrides))
  if gif_cameras or gif_image_size:
    spec = _gif_view(spec, gif_path, gif_cameras, gif_image_size, workdir)
  want_frames = bool(gif_path)
  config, env, inputs = experiment.build(
      spec, with_cameras=experiment.needs_cameras(spec) or want_frames)
  policy_only = config.replace(num_envs=1, replay_capacity=16, min_replay_steps=0)  # no replay
  trainer = train_lib.make_train(policy_only, env, inputs)
  checkpointer = Checkpointer(os.path.join(workdir, CHECKPOINT_DIR))
  key = jax.random.PRNGKey(seed)
  abstract = jax.eval_shape(trainer.init, key)
  policy, meta = checkpointer.restore_policy(
      {"policy_params": abstract.learner.policy_params,
       "normalizer": abstract.learner.normalizer})
  q_table = None
  if scheduled:
    if config.scheduler == "uniform":
      raise ValueError("%s trained with the uniform scheduler: it has no table to schedule "
                       "with" % workdir)
    q_table = jnp.asarray(checkpointer.restore_scheduler()["q_table"])
  checkpointer.close()
  names = list(trainer.task_names)
  if schedule:
    unknown = [n for n in schedule if n not in names]
    if unknown:
      raise ValueError("schedule tasks %s are not tasks of %s; its tasks: %s"
                       % (unknown, workdir, ", ".join(names)))
    q_table = jnp.asarray(trainer.scheduler.plan_table([names.index(n) for n in schedule]))
  main = trainer.inputs.main_task
  others = tuple(t for t in range(len(trainer.task_names)) if t != main)
  tasks = (main,) + (others if all_tasks and q_table is None else ())
  start = time.time()
  results = chunked_eval.evaluate_in_chunks(
      trainer.evaluate, policy["policy_params"], policy["normalizer"], key, num_envs,
      tasks=tasks, max_envs=max_envs_per_call, record_frames=want_frames,
      sample_actions=sample_actions, q_table=q_table, trace_envs=trace_envs)
  out = evaluation_summary(results, trainer.task_names, main)
  out["env_steps"] = meta.get("env_steps")
  out["num_envs_per_task"] = num_envs
  out["envs_per_call"] = chunked_eval.call_sizes(num_envs, tasks, max_envs_per_call)[0] * len(tasks)
  out["actions"] = "sampled" if sample_actions else "greedy"
  out["intentions"] = ("scheduled" if scheduled else "fixed schedule" if schedule
                       else "one task per episode")
  out["env_overrides"] = list(spec.env_overrides)
  if schedule:
    out["schedule"] = list(schedule)
  if q_table is not None:
    sequences = collections.Counter(" > ".join(names[t] for t in row if t >= 0)
                                    for row in np.asarray(results["intentions"]))
    out["scheduled_sequences"] = dict(sequences.most_common())
  out["eval_wall_clock_s"] = time.time() - start
  if want_frames:
    write_gif(results["frames"], gif_path)
    out["gif"] = gif_path
  output = output or os.path.join(workdir, "eval_%s.json" % meta.get("env_steps"))
  os.makedirs(os.path.dirname(os.path.abspath(output)), exist_ok=True)
  if trace_envs:
    out["trace"] = os.path.splitext(output)[0] + "_trace.csv"
    write_trace(results["trace"], out["trace"], trainer.task_names)
  with open(output, "w") as f:
    json.dump(out, f, indent=2, sort_keys=True)
  out["json"] = output
  return out


# evaluate's trace columns (m; grasp 0/1; finger ticks), in the CSV's order after step, env.
TRACE_COLUMNS = ("tcp_z", "green_z", "grasp", "finger_ticks", "tcp_x", "tcp_y", "green_x",
                 "green_y", "yellow_x", "yellow_y", "yellow_z")


def write_trace(trace: Dict[str, np.ndarray], path: str,
                task_names: Optional[Sequence[str]] = None) -> None:
  """evaluate's 'trace' (leaves [T, n], [T, n, A], [T, n, K], [T, n, D]) -> CSV, one row per
  (step, env): the scalars, the actions, then (where traced) the acting intention, each task's
  reward (`reward_<task name>`) and the representation's embedding (`z_<i>`)."""
  steps, n = np.asarray(trace["tcp_z"]).shape
  blocks = [([k], np.asarray(trace[k])[..., None]) for k in TRACE_COLUMNS if k in trace]
  actions = np.asarray(trace["action"])
  blocks.append((["action_%d" % i for i in range(actions.shape[-1])], actions))
  if "intention" in trace:
    blocks.append((["intention"], np.asarray(trace["intention"])[..., None]))
  if "rewards" in trace:
    rewards = np.asarray(trace["rewards"])
    names = [str(i) for i in range(rewards.shape[-1])] if task_names is None else task_names
    if len(names) != rewards.shape[-1]:
      raise ValueError("%d task names for %d traced rewards" % (len(names), rewards.shape[-1]))
    blocks.append((["reward_%s" % name for name in names], rewards))
  if "z" in trace:
    z = np.asarray(trace["z"])
    blocks.append((["z_%d" % i for i in range(z.shape[-1])], z))
  header = ["step", "env"] + [label for labels, _ in blocks for label in labels]
  values = np.concatenate([x.astype(np.float64) for _, x in blocks], axis=-1)  # [T, n, C]
  integral = {0, 1} | ({header.index("intention")} if "intention" in trace else set())
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  with open(path, "w") as f:
    f.write(",".join(header) + "\n")
    for t in range(steps):
      for e in range(n):
        row = [t, e] + list(values[t, e])
        f.write(",".join("%d" % v if i in integral else "%.5g" % v
                         for i, v in enumerate(row)) + "\n")


def _gif_view(spec: experiment.Spec, gif_path: Optional[str], cameras: Sequence[str],
              image_size: int, workdir: str) -> experiment.Spec:
  """`spec` rendering the GIF's cameras at its size; ValueError where that would change what
  the policy sees, or where there is no GIF to draw."""
  if not gif_path:
    raise ValueError("gif_cameras / gif_image_size set the GIF's view: give a GIF path too")
  if experiment.needs_cameras(spec):
    raise ValueError("%s's policy sees its cameras' images (inputs %s, aux tasks %s): other "
                     "cameras or sizes would change what it acts on, so its GIF shows its own"
                     % (workdir, spec.inputs, spec.aux_tasks))
  if cameras and spec.task == "point_mass":
    raise ValueError("point_mass has one view and no cameras to choose")
  if image_size < 0:
    raise ValueError("gif_image_size=%d must be > 0 (0: the run's)" % image_size)
  return dataclasses.replace(spec, cameras=list(cameras) or list(spec.cameras),
                             image_size=image_size or spec.image_size)


def write_gif(frames: np.ndarray, path: str, fps: int = 20) -> None:
  """frames u8[T, C, H, W, 3] -> GIF with the C cameras side by side."""
  from PIL import Image  # pylint: disable=g-import-not-at-top
  frames = np.asarray(frames)
  tiled = np.concatenate(list(np.moveaxis(frames, 1, 0)), axis=2)  # [T, H, C*W, 3]
  images = [Image.fromarray(f) for f in tiled]
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
