r"""Trains one representation model on camera images (or sets up an untrained one).

  python experiments/train_representation.py --model=transporter --workdir=/tmp/tp \
      --dataset_dir=/data/reps --steps=20000 --image_size=64 --camera=front_left

Without --dataset_dir the synthetic moving-squares source is used (CPU smoke runs).
Writes under --workdir: orbax checkpoints (resumed when present), TensorBoard
scalars (tb/, when tensorboardX is installed), the same scalars in log.csv (step,
training wall-clock without --eval_every_s evaluations, images/s, every loss term),
held-out quality-bar metrics in evals.csv (--eval_every_s), Figure-2-style PNGs
(figures/), and for disentangled models the Small / Medium dimension subsets chosen after training (selection.json, also in
the checkpoint's meta). --stop_after_s checkpoints and stops after that many seconds
of training; rerunning on the same workdir resumes (the agent's images are 64 px,
the default here). Disentangled models (beta_vae_disentangled, monet,
transporter) always train the full model: --size only names the run.
"""

import json
import os
import time

import repmatters  # noqa: F401  (XLA flags before jax)

from absl import app
from absl import flags
from absl import logging
import jax
import numpy as np
import tqdm

from repmatters import csv_log
from repmatters import flag_checks
from repmatters import representations
from repmatters import stop_signals
from repmatters.representations import evaluation
from repmatters.representations import figures
from repmatters.representations import metrics
from repmatters.representations import sources
from repmatters.representations import train

_MODEL = flags.DEFINE_string("model", "beta_vae_entangled", "Representation name.")
_SIZE = flags.DEFINE_enum("size", "full", ["small", "medium", "full"], "Embedding size.")
_DATASET_DIR = flags.DEFINE_string("dataset_dir", "", "Dataset (empty: synthetic squares).")
_WORKDIR = flags.DEFINE_string("workdir", None, "Output directory.", required=True)
_STEPS = flags.DEFINE_integer("steps", 10_000, "Total optimiser steps.")
_BATCH_SIZE = flags.DEFINE_integer("batch_size", 0, "Batch size (0: the model's default).")
_SEED = flags.DEFINE_integer("seed", 0, "Seed.")
_IMAGE_SIZE = flags.DEFINE_integer("image_size", 64, "Image side in pixels (the agent's: 64).")
_CAMERA = flags.DEFINE_string("camera", "front_left",
                              "Camera of the dataset (needs --dataset_dir: the synthetic squares "
                              "have no cameras).")
_LEARNING_RATE = flags.DEFINE_float("learning_rate", None, "Override the learning rate.")
_BETA = flags.DEFINE_float("beta", None, "Override beta (VAEs, MONet).")
_CONFIG = flags.DEFINE_string("config", "", "JSON dict of further make() overrides.")
_PAIR_EPISODES = flags.DEFINE_enum(
    "pair_episodes", "same", ["same", "any"],
    "Frame pairs (Transporter): both frames from one episode, or the target from any episode.")
_LOG_EVERY = flags.DEFINE_integer("log_every", 50, "Steps between scalar logs (>= 1).")
_NUM_DEVICES = flags.DEFINE_integer("num_devices", 0, "Data-parallel devices (0: all local ones).")
_FIGURE_EVERY = flags.DEFINE_integer("figure_every", 1000,
                                     "Steps between figures (0: only the final one).")
_CHECKPOINT_EVERY = flags.DEFINE_integer(
    "checkpoint_every", 1000, "Steps between checkpoints (0: none by steps; --checkpoint_every_s "
    "and the final checkpoint still apply).")
_CHECKPOINT_EVERY_S = flags.DEFINE_float("checkpoint_every_s", 120.0,
                                         "Seconds between checkpoints (also; 0: none by time).")
_STOP_AFTER_S = flags.DEFINE_float("stop_after_s", 0.0,
                                   "Checkpoint and stop after this many seconds (0: never).")
_STEPS_PER_CALL = flags.DEFINE_integer(
    "steps_per_call", 1, "Optimiser steps per jitted call (a lax.scan over that many batches, "
    "rendered together; speeds up small models).")
_EVAL_EVERY_S = flags.DEFINE_float(
    "eval_every_s", 0.0, "Seconds of training between held-out evaluations (split 'eval', the "
    "quality-bar metrics of evaluate_representation.py) written to evals.csv (0: none).")
_EVAL_FRAMES = flags.DEFINE_integer("eval_frames", 256, "Frames per periodic evaluation.")
_SELECTION_SAMPLES = flags.DEFINE_integer("selection_samples", 2048,
                                          "Frames used to choose Small / Medium dims.")

DEFAULT_BATCH = {"beta_vae_entangled": 16, "beta_vae_disentangled": 16, "monet": 64,
                 "transporter": 64, "colour_segmentation": 16, "random_projection": 16}


def overrides() -> dict:
  out = json.loads(_CONFIG.value) if _CONFIG.value else {}
  if _LEARNING_RATE.value is not None:
    out["learning_rate"] = _LEARNING_RATE.value
  if _BETA.value is not None:
    out["beta"] = _BETA.value
  return out


def gather(source, num: int):
  """Concatenate source batches up to `num` frames -> dict of arrays."""
  parts, n = [], 0
  while n < num:
    b = next(source)
    parts.append(b)
    n += len(b["factors"])
  return {k: np.concatenate([p[k] for p in parts])[:num] for k in parts[0]}


def choose_selection(rep, params, source):
  """{'small': dims, 'medium': dims} by DCI importance for the green / yellow factors."""
  frames = gather(source, _SELECTION_SAMPLES.value)
  codes = np.concatenate([np.asarray(rep.encode_full(params, frames["images"][i:i + 256]))
                          for i in range(0, len(frames["images"]), 256)])
  imp, _, r2 = metrics.importance_matrix(codes, frames["factors"])
  names = list(source.factor_names)
  out = {size: list(metrics.select_dimensions(imp, names, k))
         for size, k in representations.interface.SIZE_DIMS.items() if k <= rep.full_dim}
  info = {"selection": out, "factor_names": names, "informativeness": r2.tolist(),
          "selected_names": {s: [rep.dim_names[i] for i in d] for s, d in out.items()},
          "importance": imp.tolist()}
  return out, info


def write_figure(rep, params, batch, step, writer):
  out = jax.device_get(rep.outputs(params, train.device_batch(batch), jax.random.PRNGKey(0)))
  image = figures.figure(rep, out)
  path = figures.save_png(image, os.path.join(_WORKDIR.value, "figures", f"step_{step:08d}.png"))
  writer.add_image("figure", image, step, dataformats="HWC")
  return path


class _NoWriter:
  """Stands in for tensorboardX's SummaryWriter where tensorboardX is not installed."""

  def add_scalar(self, *args, **kwargs):
    pass

  def add_image(self, *args, **kwargs):
    pass

  def close(self):
    pass


def _summary_writer(logdir: str):
  try:
    import tensorboardX  # pylint: disable=import-outside-toplevel
  except ImportError:
    print("tensorboardX is not installed: no TensorBoard scalars")
    return _NoWriter()
  return tensorboardX.SummaryWriter(logdir)


class PeriodicEvaluation:
  """Held-out quality-bar metrics during training, one evals.csv row per evaluation."""

  def __init__(self, rep, workdir: str, batch_size: int):
    kw = dict(image_size=_IMAGE_SIZE.value, batch_size=batch_size, seed=_SEED.value + 1,
              camera=_CAMERA.value, split="eval")
    self.rep = rep
    self.single = sources.make_source(_DATASET_DIR.value, pairs=False, **kw)
    self.pairs = sources.make_source(_DATASET_DIR.value, pairs=True, **kw) if rep.paired else None
    # MIG / DCI also on scenes with independent factors (data.independent; dataset runs only).
    self.independent = (sources.make_source(_DATASET_DIR.value, pairs=False, segmentation=False,
                                            factor_sampling="independent", **kw)
                        if _DATASET_DIR.value else None)
    self.log = csv_log.CsvLog(os.path.join(workdir, "evals.csv"))

  def __call__(self, params, step: int, train_wall_s: float) -> dict:
    t = time.time()
    result = evaluation.evaluate(self.rep, params, self.single, self.pairs, _EVAL_FRAMES.value,
                                 threshold=evaluation.KEYPOINT_THRESHOLD_PX,
                                 independent=self.independent)
    row = {"step": step, "train_wall_s": train_wall_s, "eval_s": time.time() - t,
           **evaluation.scalars(result)}
    self.log.write(row)
    return row


def check_flags() -> None:
  """app.UsageError for flag values the training loop cannot use, before anything is built."""
  if _LOG_EVERY.value < 1:
    raise app.UsageError("--log_every must be >= 1 (steps between scalar logs), got %d"
                         % _LOG_EVERY.value)
  for holder in (_FIGURE_EVERY, _CHECKPOINT_EVERY):
    if holder.value < 0:
      raise app.UsageError("--%s must be >= 0 (0: off), got %d" % (holder.name, holder.value))
  if _CHECKPOINT_EVERY_S.value < 0:
    raise app.UsageError("--checkpoint_every_s must be >= 0 (0: off), got %g"
                         % _CHECKPOINT_EVERY_S.value)
  flag_checks.at_least_one(_STEPS_PER_CALL)
  if _BATCH_SIZE.value < 0:
    raise app.UsageError("--batch_size must be >= 0 (0: the model's default), got %d"
                         % _BATCH_SIZE.value)
  if flags.FLAGS[_CAMERA.name].present and not _DATASET_DIR.value:
    raise app.UsageError("--camera=%s needs --dataset_dir: the synthetic squares (no "
                         "--dataset_dir) have no cameras" % _CAMERA.value)


def main(argv):
  del argv
  check_flags()
  logging.set_verbosity(logging.WARNING)  # orbax logs every save at INFO
  name = representations.canonical_name(_MODEL.value)
  size = _SIZE.value
  shared = representations.selects_dims(name)   # small / medium: dims of one full model
  model_size = "full" if shared else size
  over = overrides()
  rep = representations.make(name, model_size, image_size=_IMAGE_SIZE.value, **over)
  batch_size = _BATCH_SIZE.value or DEFAULT_BATCH.get(name, int(rep.config.get("batch_size", 16)))
  workdir = os.path.abspath(_WORKDIR.value)
  os.makedirs(workdir, exist_ok=True)

  per_call = _STEPS_PER_CALL.value
  pair_kw = ({"pair_episodes": _PAIR_EPISODES.value}
             if rep.paired and _PAIR_EPISODES.value != "same" else {})
  if pair_kw and not _DATASET_DIR.value:
    raise app.UsageError("--pair_episodes=%s needs --dataset_dir" % _PAIR_EPISODES.value)
  if not _DATASET_DIR.value:
    print("no --dataset_dir: training on synthetic moving squares (a smoke run; "
          "experiments/generate_dataset.py writes the basket dataset)")
  source = sources.make_source(_DATASET_DIR.value, image_size=_IMAGE_SIZE.value,
                               batch_size=batch_size * per_call, pairs=rep.paired,
                               seed=_SEED.value, camera=_CAMERA.value, split="train", **pair_kw)
  eval_source = sources.make_source(_DATASET_DIR.value, image_size=_IMAGE_SIZE.value,
                                    batch_size=min(batch_size, 16), pairs=rep.paired,
                                    seed=_SEED.value, camera=_CAMERA.value, split="eval")
  figure_batch = next(eval_source)
  meta = {"name": name, "size": model_size, "image_size": _IMAGE_SIZE.value, "overrides": over,
          "config": dict(rep.config), "batch_size": batch_size, "seed": _SEED.value,
          "data": {"dataset_dir": _DATASET_DIR.value, "camera": _CAMERA.value,
                   "pair_episodes": _PAIR_EPISODES.value},
          "factor_names": list(source.factor_names), "selection": {}}

  ckpt = train.Checkpointer(train.checkpoint_dir(workdir))
  state = train.create_train_state(rep, jax.random.PRNGKey(_SEED.value), figure_batch)
  if ckpt.latest_step() is not None:
    old = ckpt.restore_meta()
    for key in ("name", "size", "image_size"):
      if old[key] != meta[key]:
        raise ValueError(f"{workdir} holds a checkpoint with {key}={old[key]!r}, not {meta[key]!r}")
    state = ckpt.restore(state)
    meta["selection"] = old.get("selection", {})
    meta["train_wall_s"] = float(old.get("train_wall_s", 0.0))
    print(f"resumed from step {int(state.step)}")
  writer = _summary_writer(os.path.join(workdir, "tb"))

  start = int(jax.device_get(state.step))
  stopped_by = None  # Ctrl-C / SIGTERM: save after the step under way, exit 130 / 143
  if rep.trainable and start < _STEPS.value:
    single_step = train.make_train_step(rep)
    multi_step = train.make_train_steps(rep, per_call) if per_call > 1 else None
    state, put_batch = train.data_parallel(state, _NUM_DEVICES.value)
    frames_per_step = batch_size * (2 if rep.paired else 1)
    bar = tqdm.tqdm(total=_STEPS.value, initial=start, desc=f"{name}/{size}", unit="step")
    log = csv_log.CsvLog(os.path.join(workdir, "log.csv"))
    t_start = t_last = t_ckpt = time.time()
    wall_before = float(meta.get("train_wall_s", 0.0))
    n_last = done = start
    crossed = lambda every, before, after: every > 0 and after // every > before // every
    evaluate = (PeriodicEvaluation(rep, workdir, 64)
                if _EVAL_EVERY_S.value > 0 else None)
    t_eval, eval_s = time.time(), 0.0
    train_wall = lambda now: wall_before + now - t_start - eval_s  # evaluation time excluded
    with stop_signals.StopRequest(f"training {name}/{size} in {workdir}") as stop:
      while done < _STEPS.value:
        frames = train.device_batch(next(source))
        if multi_step is not None and _STEPS.value - done >= per_call:
          batch = put_batch(train.stack_batches(frames, per_call), batch_axis=1)
          state, m = multi_step(state, batch)
          n = per_call
        else:  # one step (also the last steps when fewer than --steps_per_call are left)
          state, m = single_step(state, put_batch({k: v[:batch_size] for k, v in frames.items()}))
          n = 1
        before, done = done, done + n
        if crossed(_LOG_EVERY.value, before, done) or done == _STEPS.value:
          m = jax.device_get(m)
          now = time.time()
          rate = (done - n_last) * frames_per_step / max(now - t_last, 1e-9)
          t_last, n_last = now, done
          for k, v in m.items():
            writer.add_scalar(f"train/{k}", float(v), done)
          writer.add_scalar("train/images_per_second", rate, done)
          log.write({"step": done, "wall_s": train_wall(now), "images_per_s": rate,
                     **{k: float(v) for k, v in m.items()}})
          bar.set_postfix(loss=f"{float(m['loss']):.4g}", img_s=f"{rate:.0f}")
        if crossed(_FIGURE_EVERY.value, before, done):
          write_figure(rep, state.params, figure_batch, done, writer)
        now = time.time()
        out_of_time = ((_STOP_AFTER_S.value > 0 and now - t_start >= _STOP_AFTER_S.value)
                       or stop.requested is not None)
        if evaluate is not None and (now - t_eval >= _EVAL_EVERY_S.value or out_of_time
                                     or done >= _STEPS.value):
          row = evaluate(state.params, done, train_wall(now))  # time-to-bar reads off evals.csv
          bar.write(f"{name} step {done}: " + ", ".join(
              f"{k} {v:.3g}" for k, v in row.items()
              if k.startswith(("reconstruction_mse", "fg_ari", "mig_full",
                               "keypoints/min_within"))))
          spent = time.time() - now
          eval_s += spent
          t_last += spent  # images/s counts training time only
          now = t_eval = time.time()
        due = (crossed(_CHECKPOINT_EVERY.value, before, done)
               or (_CHECKPOINT_EVERY_S.value > 0 and now - t_ckpt >= _CHECKPOINT_EVERY_S.value))
        meta["train_wall_s"] = train_wall(now)
        if due and done < _STEPS.value:
          ckpt.save(state, meta)
          t_ckpt = now
        bar.update(n)
        if out_of_time and done < _STEPS.value:
          why = stop.requested or "time budget reached"
          print(f"\n{name}/{size}: {why} after {now - t_start:.0f} s at step {done} "
                f"of {_STEPS.value}; rerun on {workdir} to resume")
          break
    stopped_by = stop.requested
    bar.close()

  step = int(jax.device_get(state.step))
  if shared:
    selection_source = sources.make_source(
        _DATASET_DIR.value, image_size=_IMAGE_SIZE.value, batch_size=256, pairs=False,
        seed=_SEED.value, camera=_CAMERA.value, split="eval")
    meta["selection"], info = choose_selection(rep, state.params, selection_source)
    with open(os.path.join(workdir, "selection.json"), "w") as f:
      json.dump(info, f, indent=1)
    print(f"selection: {info['selected_names']}")
  ckpt.save(state, meta)
  path = write_figure(rep, state.params, figure_batch, step, writer)
  writer.close()
  ckpt.close()
  print(f"{name}/{size}: step {step}, checkpoint in {train.checkpoint_dir(workdir)}, figure {path}")
  return stop_signals.exit_code(stopped_by)


if __name__ == "__main__":
  app.run(main)
