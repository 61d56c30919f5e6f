"""Host-side logging: TensorBoard scalars and a CSV of episode returns / success per task."""

import csv
import os
from typing import Dict, Optional, Sequence

from repmatters.csv_log import CsvLog

CHUNK_COLUMNS = ("env_steps", "wall_clock_s", "num_updates", "perf/env_steps_per_s",
                 "perf/updates_per_s", "eval/success", "eval/main_return", "eval/success_any",
                 "eval/success_tail", "eval/final_main_reward", "eval/scheduled_success",
                 "eval/scheduled_main_return")

# Episodes of the envs pinned to the main task (config.main_task_fraction > 0), else empty.
PINNED_COLUMNS = ("pinned_episodes", "pinned_success", "pinned_success_any")


def _open_csv(path: str, columns: Sequence[str]):
  new_file = not os.path.exists(path) or os.path.getsize(path) == 0
  handle = open(path, "a", newline="")
  writer = csv.writer(handle)
  if new_file:
    writer.writerow(columns)
    handle.flush()
  return handle, writer


class TrainLogger:
  """Writes every chunk summary to TensorBoard, episode results to `episodes.csv`, and the
  throughput and greedy-evaluation figures of every chunk to `chunks.csv`.

  episodes.csv has one row per chunk in which episodes finished: env_steps, wall_clock_s,
  episodes, success, success_any, return_<task> for every task and PINNED_COLUMNS. chunks.csv has one row per
  chunk (CHUNK_COLUMNS; eval columns empty when no evaluation ran; a resumed run of an older
  version's file widens its header), so the figures survive where tensorboardX is not
  installed. Both append on resume.
  """

  def __init__(self, workdir: str, task_names: Sequence[str], tensorboard: bool = True):
    os.makedirs(workdir, exist_ok=True)
    self.task_names = tuple(task_names)
    self.csv_path = os.path.join(workdir, "episodes.csv")
    self.columns = (["env_steps", "wall_clock_s", "episodes", "success", "success_any"] +
                    ["return_%s" % name for name in self.task_names] +
                    list(PINNED_COLUMNS))
    self._csv_file, self._csv = _open_csv(self.csv_path, self.columns)
    self.chunks_path = os.path.join(workdir, "chunks.csv")
    self._chunks = CsvLog(self.chunks_path)
    self._tb = None
    if tensorboard:
      try:
        from tensorboardX import SummaryWriter  # pylint: disable=g-import-not-at-top
      except ImportError:
        print("tensorboardX is not installed: no TensorBoard scalars (episodes.csv still written)")
      else:
        self._tb = SummaryWriter(os.path.join(workdir, "tb"))

  def write(self, summary: Dict[str, float], wall_clock_s: float,
            extra: Optional[Dict[str, float]] = None) -> None:
    step = int(summary["env_steps"])
    values = dict(summary)
    values["wall_clock_s"] = wall_clock_s
    if extra:
      values.update(extra)
    if self._tb is not None:
      for key, value in values.items():
        if key != "env_steps":
          self._tb.add_scalar(key, value, step)
      self._tb.flush()
    row = {"env_steps": step, "wall_clock_s": "%.3f" % wall_clock_s}
    row.update({k: "" if values.get(k) is None else repr(float(values[k]))
                for k in CHUNK_COLUMNS[2:]})
    self._chunks.write(row)
    if summary.get("episodes", 0) > 0:
      row = [step, "%.3f" % wall_clock_s, int(summary["episodes"]), summary["success"],
             summary["success_any"]]
      row += [summary["return/%s" % name] for name in self.task_names]
      row += [summary.get(k, "") for k in PINNED_COLUMNS]
      self._csv.writerow(row)
      self._csv_file.flush()

  def close(self) -> None:
    self._csv_file.close()
    if self._tb is not None:
      self._tb.close()
