"""What the SAC-Q scheduler of a train_agent run has learned (CPU is enough).

  python experiments/scheduler_table.py --workdir=runs/lift_state_sacq_improved_seed0

Reads the newest checkpoint (any machine's: MuJoCo Warp runs from the GPU included) and prints,
for the table that drives episodes now (the main task's once its reward has been seen, else
each stand-in's), the visited rows per segment: the intentions run so far and the estimated
mean reward per step of the rest of the episode for each next intention. Also the improved
rule's per-task statistics (reward seen, recent reward gain) and, for the acting envs, how often
each intention sequence is running. Writes the same as JSON (--output).
"""

import collections
import json
import os

from absl import app, flags
import numpy as np

from repmatters.agents import checkpoint as checkpoint_lib
from repmatters.agents import runner
from repmatters.agents import schedulers
from repmatters import quiet_logs

FLAGS = flags.FLAGS
flags.DEFINE_string("workdir", None, "train_agent workdir", required=True)
flags.DEFINE_integer("top", 5, "rows per segment")
flags.DEFINE_integer("table", -1, "table to show (-1: the main task's; sacq_improved keeps one "
                     "per stand-in task)")
flags.DEFINE_string("output", "", "JSON path (default <workdir>/scheduler_table.json)")


def summarize(workdir: str, table: int = -1, top: int = 5):
  ckpt_dir = os.path.join(workdir, runner.CHECKPOINT_DIR)
  if not os.path.isdir(ckpt_dir):
    raise FileNotFoundError("no checkpoints under %s" % workdir)
  ckpt = checkpoint_lib.Checkpointer(ckpt_dir)
  meta = ckpt.read_meta()
  sched = ckpt.restore_scheduler()
  ckpt.close()
  names = list(meta["task_names"])
  cfg = meta["config"]
  q = np.asarray(sched["q_table"])  # [J, H, P, K]
  k = len(names)
  if cfg["scheduler"] == "uniform":
    raise ValueError("%s trained with the uniform scheduler: it has no table" % workdir)
  history_length = int(round(np.log(q.shape[2]) / np.log(k + 1))) if q.shape[2] > 1 else 0
  main = int(meta["main_task"])
  if table < 0:
    table = main if q.shape[0] > 1 else 0
  if not 0 <= table < q.shape[0]:
    raise ValueError("--table must be in [0, %d)" % q.shape[0])
  rows = schedulers.describe_table(q, table, k, history_length, top)
  for r in rows:
    r["prefix"] = [names[t] for t in r["prefix"]]
    r["values"] = {names[t]: v for t, v in r["values"].items()}
    r["best_next"] = names[r["best_next"]]
  history = np.asarray(sched["history"])
  running = collections.Counter(" > ".join(names[t] for t in h if t >= 0) for h in history)
  per_task = {n: {"reward_seen": bool(np.asarray(sched["reward_seen"])[i]),
                  "reward_fast": float(np.asarray(sched["reward_fast"])[i]),
                  "reward_slow": float(np.asarray(sched["reward_slow"])[i]),
                  "executed_reward": float(np.asarray(sched["executed_reward"])[i])}
              for i, n in enumerate(names)}
  return {"workdir": workdir, "env_steps": meta.get("env_steps"), "scheduler": cfg["scheduler"],
          "table": names[table] if q.shape[0] > 1 else "main", "main_task": names[main],
          "main_reward_seen": bool(np.asarray(sched["main_reward_seen"])),
          "episodes": float(np.asarray(sched["episodes"])),
          "segments": int(q.shape[1]), "switch_every": cfg["switch_every"],
          "rows": rows, "per_task": per_task,
          "running_sequences": dict(running.most_common(10))}


def main(argv):
  quiet_logs.hide_library_info()  # orbax's INFO lines, ~80 per checkpoint
  del argv
  if not os.path.isdir(FLAGS.workdir):
    raise app.UsageError("%s is not a directory" % FLAGS.workdir)
  out = summarize(FLAGS.workdir, FLAGS.table, FLAGS.top)
  print("%s: %s scheduler at %s env steps, %d episodes; table of %s (main task %s, reward "
        "seen: %s); %d segments of %d steps" % (
            out["workdir"], out["scheduler"], out["env_steps"], out["episodes"], out["table"],
            out["main_task"], out["main_reward_seen"], out["segments"], out["switch_every"]))
  print("segment  run so far -> value of each next intention (mean reward per step to go)")
  for r in out["rows"]:
    values = "  ".join("%s %.3f" % kv for kv in r["values"].items())
    print("  %d  [%s] -> %s" % (r["segment"], " > ".join(r["prefix"]) or "start", values))
  print("per task (improved rule):")
  for n, v in out["per_task"].items():
    print("  %-14s seen %-5s fast %.3f slow %.3f executed %.3f" % (
        n, v["reward_seen"], v["reward_fast"], v["reward_slow"], v["executed_reward"]))
  print("sequences running now (envs):")
  for seq, count in out["running_sequences"].items():
    print("  %4d  %s" % (count, seq))
  path = FLAGS.output or os.path.join(FLAGS.workdir, "scheduler_table.json")
  with open(path, "w") as f:
    json.dump(out, f, indent=2)
  print("wrote", path)


if __name__ == "__main__":
  app.run(main)
