"""Host programs behind experiments/train_agent.py and experiments/evaluate.py.

`run_training` trains in jitted chunks, logs every chunk (TensorBoard, CSV, progress bar with
env-steps/s), checkpoints with orbax every `checkpoint_every_s` seconds and at the end, and
resumes from the newest checkpoint of the workdir; with `num_devices` > 1 the envs, replay and
learner batch are sharded over that many devices (sharding.py). `run_evaluation` restores the
newest policy and runs the jitted greedy evaluation.
"""

import collections
import json
import logging
import os
import time
from typing import Any, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.agents import checkpoint as checkpoint_lib
from repmatters.agents import experiment
from repmatters.agents import sharding
from repmatters.agents import train as train_lib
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


# Per-env acting state: reset (from a fresh init) when a checkpoint's env state does not fit the
# running program, e.g. written under MuJoCo Warp and resumed on a machine without it.
PER_ENV_FIELDS = (("env_state",), ("agent_obs",), ("episodes",)) + tuple(
    ("scheduler", f) for f in ("intention", "segment", "step", "history", "segment_returns",
                               "stand_in", "pending"))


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
    keep = PER_ENV_FIELDS + (() if checkpointer.save_replay else (("replay",),))
    state = checkpoint_lib.graft(fresh, raw, keep)
    return state, checkpointer.read_meta()


def run_training(spec: experiment.Spec, workdir: str, total_env_steps: int,
                 checkpoint_every_s: float = 300.0, stop_after_s: float = 0.0,
                 eval_every_chunks: int = 0, progress: bool = True,
                 save_replay: bool = True, num_devices: Optional[int] = 1) -> Dict[str, Any]:
  """Trains (resuming if the workdir has a checkpoint); returns the last chunk summary.

  num_devices: devices to shard over (None or 0: all); 1 is the plain single-device program.
  """
  os.makedirs(workdir, exist_ok=True)
  stored = experiment.read_spec(workdir)
  if stored is not None and stored.to_dict() != spec.to_dict():
    logging.warning("workdir %s was started with %s; resuming with that spec (ignoring %s)",
                    workdir, stored.to_dict(), spec.to_dict())
    spec = stored
  experiment.write_spec(workdir, spec)
  config, env, inputs = experiment.build(spec)
  num_devices = sharding.resolve_num_devices(num_devices)
  trainer = sharding.make_sharded_train(config, env, inputs, num_devices)
  checkpointer = Checkpointer(os.path.join(workdir, CHECKPOINT_DIR), save_replay=save_replay)
  key = jax.random.PRNGKey(spec.seed)

  wall_offset = 0.0
  if checkpointer.latest_step() is not None:
    state, meta = _restore(checkpointer, trainer, key)
    if num_devices > 1:
      state = sharding.shard_state(state, sharding.make_mesh(num_devices))
    wall_offset = float(meta.get("wall_clock_s", 0.0))
    logging.info("resumed from %s at %d env steps", workdir, int(state.env_steps))
  else:
    state = trainer.init(key)
  start_time = time.time()
  elapsed = lambda: wall_offset + time.time() - start_time

  log = TrainLogger(workdir, trainer.task_names)
  bar = None
  if progress:
    from tqdm import tqdm  # pylint: disable=g-import-not-at-top
    bar = tqdm(total=total_env_steps, initial=min(int(state.env_steps), total_env_steps),
               unit="step", unit_scale=True, dynamic_ncols=True)
  last_save = time.time()
  summary: Dict[str, Any] = {"env_steps": float(state.env_steps)}
  chunks = 0
  try:
    while int(state.env_steps) < total_env_steps:
      steps_before, updates_before = int(state.env_steps), int(state.learner.num_updates)
      chunk_start = time.time()
      state, metrics = trainer.chunk(state)
      summary = train_lib.summarize_chunk(metrics, trainer.task_names)
      chunk_s = time.time() - chunk_start
      chunks += 1
      rates = {"perf/env_steps_per_s": (summary["env_steps"] - steps_before) / chunk_s,
               "perf/updates_per_s": (summary["num_updates"] - updates_before) / chunk_s}
      if eval_every_chunks and chunks % eval_every_chunks == 0:
        results = trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                   jax.random.fold_in(key, chunks),
                                   tasks=(trainer.inputs.main_task,))
        ev = evaluation_summary(results, trainer.task_names, trainer.inputs.main_task)
        rates["eval/success"] = ev["success_rate"]
        rates["eval/main_return"] = ev["main_return"]
        rates["eval/success_any"] = ev["success_any_rate"]
        rates["eval/success_tail"] = ev["success_tail_rate"]
        rates["eval/final_main_reward"] = ev["final_main_reward"]
        if trainer.config.scheduler != "uniform":  # the agent as SAC-Q runs it (evaluate.py)
          results = trainer.evaluate(state.learner.policy_params, state.learner.normalizer,
                                     jax.random.fold_in(key, chunks),
                                     tasks=(trainer.inputs.main_task,),
                                     q_table=state.scheduler.q_table)
          ev = evaluation_summary(results, trainer.task_names, trainer.inputs.main_task)
          rates["eval/scheduled_success"] = ev["success_rate"]
          rates["eval/scheduled_main_return"] = ev["main_return"]
      log.write(summary, elapsed(), rates)
      if bar is not None:
        bar.update(int(summary["env_steps"]) - steps_before)
        postfix = {"sps": "%.0f" % rates["perf/env_steps_per_s"],
                   "ups": "%.1f" % rates["perf/updates_per_s"]}
        if "success" in summary:
          postfix["success"] = "%.2f" % summary["success"]
        bar.set_postfix(postfix)
      done = int(state.env_steps) >= total_env_steps
      out_of_time = stop_after_s and time.time() - start_time > stop_after_s
      if done or out_of_time or time.time() - last_save > checkpoint_every_s:
        checkpointer.save(int(state.env_steps), state,
                          _meta(trainer, spec, int(state.env_steps), elapsed()))
        last_save = time.time()
      if out_of_time:
        logging.info("stopping after %.0f s at %d env steps (resume to continue)",
                     time.time() - start_time, int(state.env_steps))
        break
    if chunks == 0 and checkpointer.latest_step() is None:
      checkpointer.save(int(state.env_steps), state,
                        _meta(trainer, spec, int(state.env_steps), elapsed()))
  finally:
    if bar is not None:
      bar.close()
    log.close()
    checkpointer.close()
  summary["wall_clock_s"] = elapsed()
  summary["chunks_run"] = chunks
  return summary


def run_evaluation(workdir: str, num_envs: int = 64, all_tasks: bool = True, seed: int = 1,
                   gif_path: Optional[str] = None, output: Optional[str] = None,
                   sample_actions: bool = False, scheduled: bool = False) -> Dict[str, Any]:
  """Greedy (or, with sample_actions, stochastic) evaluation of the newest checkpoint of a
  workdir; writes JSON (and a GIF). With `scheduled`, the main task's episodes run the
  intentions the checkpoint's SAC-Q table rates best, segment by segment (train.make_train's
  evaluate), and the JSON counts the intention sequences run."""
  spec = experiment.read_spec(workdir)
  if spec is None:
    raise FileNotFoundError("no %s in %s" % (experiment.SPEC_FILE, workdir))
  want_frames = bool(gif_path)
  config, env, inputs = experiment.build(
      spec, with_cameras=experiment.needs_cameras(spec) or want_frames)
  trainer = train_lib.make_train(config.replace(num_envs=1, replay_capacity=16), env, inputs)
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
  main = trainer.inputs.main_task
  others = tuple(t for t in range(len(trainer.task_names)) if t != main)
  tasks = (main,) + (others if all_tasks and not scheduled else ())
  start = time.time()
  results = trainer.evaluate(policy["policy_params"], policy["normalizer"], key,
                             num_envs_per_task=num_envs, tasks=tasks, record_frames=want_frames,
                             sample_actions=sample_actions, q_table=q_table)
  results = jax.device_get(results)
  out = evaluation_summary(results, trainer.task_names, main)
  out["env_steps"] = meta.get("env_steps")
  out["num_envs_per_task"] = num_envs
  out["actions"] = "sampled" if sample_actions else "greedy"
  out["intentions"] = "scheduled" if scheduled else "one task per episode"
  if scheduled:
    names = trainer.task_names
    sequences = collections.Counter(" > ".join(names[t] for t in row if t >= 0)
                                    for row in np.asarray(results["intentions"]))
    out["scheduled_sequences"] = dict(sequences.most_common())
  out["eval_wall_clock_s"] = time.time() - start
  if want_frames:
    write_gif(results["frames"], gif_path)
    out["gif"] = gif_path
  output = output or os.path.join(workdir, "eval_%s.json" % meta.get("env_steps"))
  with open(output, "w") as f:
    json.dump(out, f, indent=2, sort_keys=True)
  out["json"] = output
  return out


def write_gif(frames: np.ndarray, path: str, fps: int = 20) -> None:
  """frames u8[T, C, H, W, 3] -> GIF with the C cameras side by side."""
  from PIL import Image  # pylint: disable=g-import-not-at-top
  frames = np.asarray(frames)
  tiled = np.concatenate(list(np.moveaxis(frames, 1, 0)), axis=2)  # [T, H, C*W, 3]
  images = [Image.fromarray(f) for f in tiled]
  os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
  images[0].save(path, save_all=True, append_images=images[1:], duration=int(1000 / fps), loop=0)
