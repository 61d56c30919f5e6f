"""Does the improved SAC-Q rule's first phase run for push? A tiny CPU run per push layout.

  python docs/measurements/cpu_s19/push_scheduler_check.py --out=docs/measurements/cpu_s19/push_scheduler.json

Trains push from state with `--scheduler=sacq_improved` for 2,048 env steps (8 envs, 64-step
episodes, 16-unit networks: the scheduler, not learning, is what is looked at) once per
`push_layout`, then reads from each run's TensorBoard events, chunk by chunk,
`scheduler/main_reward_seen` (1 once some env saw the main task's reward), the fraction of
episodes still running a stand-in auxiliary (`scheduler/stand_in_uniform_fraction`) and the
last step's mean `match_positions` reward.
"""

import glob
import json
import os
import shutil
import struct
import subprocess
import sys
import time

from absl import app, flags

_OUT = flags.DEFINE_string("out", None, "JSON path")
_WORKDIR = flags.DEFINE_string("workdir", "/tmp/push_scheduler_check", "scratch directory")

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(
    __file__)))))
TAGS = ("scheduler/main_reward_seen", "scheduler/stand_in_uniform_fraction",
        "step_reward/match_positions")
FLAGS_TINY = ["--task=push", "--num_envs=8", "--scheduler=sacq_improved", "--progress=false",
              "--physics=jax", "--episode_length=64", "--total_env_steps=2048",
              "--override=policy_torso_size=16", "--override=policy_head_size=16",
              "--override=critic_torso_size=16", "--override=critic_head_size=16",
              "--override=batch_size=8", "--override=num_samples=4",
              "--override=unroll_length=8", "--override=iterations_per_chunk=4",
              "--override=updates_per_iteration=1", "--override=min_replay_steps=128",
              "--override=replay_capacity=4096", "--override=switch_every=16"]


def read_scalars(path):
  """{tag: [(step, value)]} from a tensorboardX event file (TFRecord framing)."""
  from tensorboardX.proto import event_pb2  # pylint: disable=import-outside-toplevel
  out = {}
  with open(path, "rb") as f:
    while True:
      header = f.read(12)
      if len(header) < 12:
        return out
      data = f.read(struct.unpack("Q", header[:8])[0])
      f.read(4)
      event = event_pb2.Event()
      event.ParseFromString(data)
      for v in event.summary.value:
        out.setdefault(v.tag, []).append((int(event.step), float(v.simple_value)))


def main(_):
  out = {"date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), "device": "CPU",
         "flags": FLAGS_TINY}
  for layout in ("unsolved", "shared"):
    workdir = os.path.join(_WORKDIR.value, layout)
    shutil.rmtree(workdir, ignore_errors=True)
    t0 = time.time()
    proc = subprocess.run([sys.executable, "experiments/train_agent.py", *FLAGS_TINY,
                           "--workdir=" + workdir, "--env_override=push_layout=" + layout],
                          cwd=ROOT, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
      raise RuntimeError("train_agent failed for %s:\n%s" % (layout, proc.stderr[-3000:]))
    scalars = read_scalars(glob.glob(os.path.join(workdir, "tb", "*"))[0])
    out[layout] = {"wall_s": time.time() - t0,
                   **{tag: scalars[tag] for tag in TAGS}}
    print(layout, json.dumps(out[layout]))
  if _OUT.value:
    with open(_OUT.value, "w") as f:
      json.dump(out, f, indent=1)


if __name__ == "__main__":
  app.run(main)
