"""Folds a visit's returned sweep runs into a carried root that the next visit continues from.

  python experiments/collect_sweep.py --returned=/tmp/visit/sweeps --into=docs/studies \
      --note="H100, session 37"
  python experiments/collect_sweep.py --returned=/work/.device/6 ...   # the pack itself

`--returned` is a visit's sweep root, or a folder holding the device suite's pack as it came
back (`runs.tar.gz`, or its 15 MB parts `runs.tar.gz.part*`), whose `sweeps/` it unpacks.

A study run needs more env steps than one GPU visit gives it, and its checkpoint (15 MB and
more) is too big to keep, so each visit returns, per <sweep>/<run>/seed_<k>: episodes.csv,
chunks.csv, experiment.json, DONE when finished, and warm_start.npz (a few MB: float16 params,
duals, normaliser, scheduler tables; the device suite's pack exports it). This appends the new
rows of the CSVs (env steps past the carried ones; wall-clock shifted to run on from the carried
run's when the visit restarted it from its warm start), replaces the warm start, copies DONE,
and logs the visit in visits.txt. `run_sweep.py --carried_root=<into>` then starts each
unfinished run from its warm start and skips the finished ones; `plot.py --root=<into>` draws
the curves over all visits.
"""

import contextlib
import csv
import glob
import os
import shutil
import sys
import tarfile
import tempfile
import time
from typing import Dict, List, Tuple

from absl import app, flags

import run_sweep  # (experiments/: the DONE file run_sweep writes)

CSV_FILES = ("episodes.csv", "chunks.csv")
COPIED = ("experiment.json",)  # kept from the first visit
REPLACED = ("warm_start.npz", run_sweep.DONE_FILE)  # the newest visit's


def _trained_steps(seed_dir: str) -> int:
  """The env steps a carried run has trained: the last row of its chunk or episode log."""
  steps = 0
  for name in CSV_FILES:
    _, rows = _read(os.path.join(seed_dir, name))
    if rows:
      steps = max(steps, int(float(rows[-1]["env_steps"])))
  return steps


def _read(path: str) -> Tuple[List[str], List[Dict[str, str]]]:
  if not os.path.isfile(path):
    return [], []
  with open(path, newline="") as f:
    reader = csv.DictReader(f)
    return list(reader.fieldnames or []), list(reader)


def merge_csv(carried_path: str, returned_path: str) -> Tuple[int, float]:
  """Appends `returned_path`'s rows past the carried env steps to `carried_path`; returns
  (rows added, wall-clock shift applied)."""
  fields, rows = _read(carried_path)
  new_fields, new_rows = _read(returned_path)
  if not new_rows:
    return 0, 0.0
  if fields and new_fields != fields:
    raise ValueError("%s has columns %s, but the carried %s has %s: not the same kind of run"
                     % (returned_path, new_fields, carried_path, fields))
  last_steps = int(float(rows[-1]["env_steps"])) if rows else -1
  last_clock = float(rows[-1]["wall_clock_s"]) if rows else 0.0
  kept = [r for r in new_rows if int(float(r["env_steps"])) > last_steps]
  if not kept:
    return 0, 0.0
  # A run restarted from its warm start counts its wall-clock from 0 again; one that resumed
  # its own checkpoint (a later pack of the same visit) runs on from the carried rows.
  shift = last_clock if rows and float(kept[0]["wall_clock_s"]) < last_clock else 0.0
  for r in kept:
    r["wall_clock_s"] = "%.3f" % (float(r["wall_clock_s"]) + shift)
  write_header = not rows
  with open(carried_path, "a" if rows else "w", newline="") as f:
    writer = csv.DictWriter(f, fieldnames=new_fields)
    if write_header:
      writer.writeheader()
    writer.writerows(kept)
  return len(kept), shift


PACK = "runs.tar.gz"  # experiments/device_suite.sh's pack, whole or in parts


@contextlib.contextmanager
def sweep_root(returned: str):
  """(root, shown_as): `returned` itself and "", or the `sweeps/` of the pack in that folder,
  unpacked for the call, and the name visits.txt gives it (collect's `shown_as`)."""
  parts = sorted(glob.glob(os.path.join(returned, PACK + ".part*")))
  whole = os.path.join(returned, PACK)
  if not os.path.isfile(whole) and not parts:
    yield returned, ""
    return
  with tempfile.TemporaryDirectory() as tmp:
    tarball = whole
    if not os.path.isfile(whole):
      tarball = os.path.join(tmp, PACK)
      with open(tarball, "wb") as f:
        for part in parts:
          with open(part, "rb") as src:
            shutil.copyfileobj(src, f)
    try:
      with tarfile.open(tarball) as tar:
        # Plain files and folders under sweeps/ only (no links, nothing outside it).
        members = [m for m in tar.getmembers() if (m.isfile() or m.isdir())
                   and os.path.normpath(m.name).split(os.sep)[0] == "sweeps"]
        safe = {"filter": "data"} if hasattr(tarfile, "data_filter") else {}  # (3.11.4 on)
        tar.extractall(os.path.join(tmp, "out"), members=members, **safe)
    except (tarfile.TarError, EOFError) as e:
      raise ValueError("%s: the pack does not unpack (%s; a part missing?)" % (returned, e))
    yield os.path.join(tmp, "out", "sweeps"), whole + ":sweeps"


def collect(returned: str, into: str, note: str = "", out=print, shown_as: str = "") -> int:
  """Folds every <sweep>/<run>/seed_<k> under `returned` into `into`; returns how many
  (visits.txt names the sources under `shown_as` in place of `returned` where given)."""
  if not os.path.isdir(returned):
    raise FileNotFoundError("no returned sweep root %s" % returned)
  count = 0
  for sweep in sorted(os.listdir(returned)):
    for run in sorted(os.listdir(os.path.join(returned, sweep))
                      if os.path.isdir(os.path.join(returned, sweep)) else []):
      run_dir = os.path.join(returned, sweep, run)
      if not os.path.isdir(run_dir):
        continue
      for seed in sorted(d for d in os.listdir(run_dir) if d.startswith("seed_")):
        src = os.path.join(run_dir, seed)
        if not os.path.isfile(os.path.join(src, "episodes.csv")):
          continue
        dst = os.path.join(into, sweep, run, seed)
        os.makedirs(dst, exist_ok=True)
        before = _trained_steps(dst)
        finished_before = os.path.isfile(os.path.join(dst, run_sweep.DONE_FILE))
        added = {}
        for name in CSV_FILES:
          if os.path.isfile(os.path.join(src, name)):
            added[name] = merge_csv(os.path.join(dst, name), os.path.join(src, name))[0]
        if finished_before and not any(added.values()):
          # A finished run the visit only skipped (the pack returns every run): no visit line.
          out("%s/%s/%s: unchanged (finished before this visit)" % (sweep, run, seed))
          continue
        for name in COPIED:
          if os.path.isfile(os.path.join(src, name)) and not os.path.exists(
              os.path.join(dst, name)):
            shutil.copy2(os.path.join(src, name), os.path.join(dst, name))
        for name in REPLACED:
          if os.path.isfile(os.path.join(src, name)):
            shutil.copy2(os.path.join(src, name), os.path.join(dst, name))
        after = _trained_steps(dst)
        _, evals = _read(os.path.join(dst, "episodes.csv"))
        evaluated = int(float(evals[-1]["env_steps"])) if evals else 0
        span = "%d -> %d env steps" % (before, after)
        if evaluated != after:
          span += " (last evaluated at %d)" % evaluated
        warm = os.path.isfile(os.path.join(src, "warm_start.npz"))
        finished = os.path.isfile(os.path.join(src, run_sweep.DONE_FILE))
        shown = shown_as + src[len(returned):] if shown_as else src
        copied_from = (run_sweep.read_json(os.path.join(src, run_sweep.DONE_FILE), {})
                       .get("copied_from", "") if finished else "")
        if warm:
          warm_line = "replaced"
        elif not finished:
          warm_line = "NOT returned (the next visit starts it anew)"
        elif os.path.isfile(os.path.join(dst, "warm_start.npz")):
          warm_line = "not returned (finished: the carried one stays)"
        else:
          warm_line = "none (finished)"
        line = "%s %s: %s; %s; warm start %s%s%s" % (
            time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), shown, span,
            ", ".join("%s +%d rows" % kv for kv in added.items()), warm_line,
            "; DONE" + (" (copied from %s, the same experiment)" % copied_from
                        if copied_from else "") if finished else "",
            "; " + note if note else "")
        with open(os.path.join(dst, "visits.txt"), "a") as f:
          f.write(line + "\n")
        out("%s/%s/%s: %s" % (sweep, run, seed, line.split(": ", 1)[1]))
        count += 1
  return count


def main(argv):
  del argv
  try:
    with sweep_root(FLAGS.returned) as (returned, shown_as):
      n = collect(returned, FLAGS.into, FLAGS.note, shown_as=shown_as)
  except (FileNotFoundError, ValueError) as e:
    print("collect_sweep: %s" % e, file=sys.stderr)
    return 1
  print("%d runs folded into %s" % (n, FLAGS.into))
  return 0 if n else 1


if __name__ == "__main__":
  flags.DEFINE_string("returned", None, "a visit's sweep root (<root>/<sweep>/<run>/seed_<k>), "
                      "or the folder its pack came back in (runs.tar.gz or runs.tar.gz.part*)",
                      required=True)
  flags.DEFINE_string("into", "docs/studies", "the carried root (run_sweep.py --carried_root)")
  flags.DEFINE_string("note", "", "what ran them, for visits.txt (card, session)")
  FLAGS = flags.FLAGS
  app.run(main)
