"""Study runs continue across visits: collect_sweep folds a visit in, run_sweep --carried_root
starts each unfinished run from its warm start and skips the finished ones."""

import csv
import json
import os
import shutil
import subprocess
import sys

import pytest

from tests.experiments._load import ROOT, load

collect_sweep = load("collect_sweep")
run_sweep = load("run_sweep")
TOY_STEPS = 512  # the toy sweep's budget: two chunks of 256 env steps


def _write(path, rows, fields=("env_steps", "wall_clock_s", "success")):
  os.makedirs(os.path.dirname(path), exist_ok=True)
  with open(path, "w", newline="") as f:
    writer = csv.writer(f)
    writer.writerow(fields)
    writer.writerows(rows)


def _rows(path):
  with open(path, newline="") as f:
    return [(int(r["env_steps"]), float(r["wall_clock_s"])) for r in csv.DictReader(f)]


def test_merge_appends_past_the_carried_steps_and_runs_the_clock_on(tmp_path):
  carried, visit = str(tmp_path / "carried.csv"), str(tmp_path / "visit.csv")
  _write(carried, [(100, 10.0, 0), (200, 20.0, 0)])
  # Restarted from the warm start: its clock starts again, so it is shifted by 20 s.
  _write(visit, [(300, 5.0, 0), (400, 15.0, 1)])
  assert collect_sweep.merge_csv(carried, visit) == (2, 20.0)
  assert _rows(carried) == [(100, 10.0), (200, 20.0), (300, 25.0), (400, 35.0)]
  # The same visit again adds nothing; a later pack of it adds only its new rows, unshifted
  # (it resumed its own checkpoint, so its clock already runs on).
  assert collect_sweep.merge_csv(carried, visit) == (0, 0.0)
  _write(visit, [(300, 5.0, 0), (400, 15.0, 1), (500, 40.0, 1)])
  assert collect_sweep.merge_csv(carried, visit) == (1, 0.0)
  assert _rows(carried)[-1] == (500, 40.0)
  # A new file is copied as it is.
  fresh = str(tmp_path / "fresh.csv")
  assert collect_sweep.merge_csv(fresh, visit) == (3, 0.0)
  assert _rows(fresh) == [(300, 5.0), (400, 15.0), (500, 40.0)]
  _write(visit, [(600, 1.0)], fields=("env_steps", "wall_clock_s"))
  with pytest.raises(ValueError, match="not the same kind of run"):
    collect_sweep.merge_csv(carried, visit)


def _export(workdir):
  env = dict(os.environ, XLA_FLAGS="--xla_cpu_use_fusion_emitters=false", JAX_PLATFORMS="cpu")
  proc = subprocess.run([sys.executable, os.path.join(ROOT, "experiments/export_warm_start.py"),
                         "--workdir=" + workdir], env=env, capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stderr[-2000:]
  assert os.path.isfile(os.path.join(workdir, "warm_start.npz"))


def test_a_run_goes_on_in_a_later_visit_from_its_warm_start(tmp_path, monkeypatch):
  monkeypatch.setenv("JAX_PLATFORMS", "cpu")
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax_cache"))
  monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
  carried = str(tmp_path / "studies")
  # Visit 1: one chunk of 256 steps, then the call ends; the pack exports its warm start.
  visit1 = str(tmp_path / "visit1")
  result = run_sweep.run_sweep("toy:uniform", 1, visit1, extra_flags=["--stop_after_s=0.001"])
  assert result["incomplete"] == ["point_mass-uniform/seed_0"]
  _export(os.path.join(visit1, "toy", "point_mass-uniform", "seed_0"))
  lines = []
  assert collect_sweep.collect(visit1, carried, note="CPU test", out=lines.append) == 1
  seed_dir = os.path.join(carried, "toy", "point_mass-uniform", "seed_0")
  assert [s for s, _ in _rows(os.path.join(seed_dir, "episodes.csv"))] == [256]
  assert "0 -> 256 env steps" in lines[0] and "CPU test" in lines[0]

  # A launch with other flags would continue the carried run under another spec: refused.
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 1, str(tmp_path / "other"), carried_root=carried,
                               extra_flags=["--override=batch_size=16"], out=lines.append,
                               launcher=lambda *a, **k: pytest.fail("launched"))
  assert result["failed"] and "trained with another spec" in lines[1], lines
  assert "--override adds ['batch_size=16']" in lines[1]

  # Visit 2, a fresh machine: the run starts from the carried warm start and finishes.
  visit2 = str(tmp_path / "visit2")
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 1, visit2, carried_root=carried, out=lines.append)
  assert result["done"] == ["point_mass-uniform/seed_0"], lines
  assert any("starting from %s" % os.path.join(seed_dir, "warm_start.npz") in l for l in lines)
  workdir2 = os.path.join(visit2, "toy", "point_mass-uniform", "seed_0")
  with open(os.path.join(workdir2, "train_agent.log")) as f:
    assert "warm start from %s" % os.path.join(seed_dir, "warm_start.npz") in f.read()
  assert [s for s, _ in _rows(os.path.join(workdir2, "episodes.csv"))] == [512]
  _export(workdir2)  # (the pack exports every run's warm start, a finished one's too)
  collect_sweep.collect(visit2, carried, out=lines.append)
  steps = _rows(os.path.join(seed_dir, "episodes.csv"))
  assert [s for s, _ in steps] == [256, 512] and steps[1][1] > steps[0][1]
  assert os.path.isfile(os.path.join(seed_dir, "DONE"))
  with open(os.path.join(seed_dir, "visits.txt")) as f:
    assert len(f.read().splitlines()) == 2

  # A finished run whose DONE was not returned (packs before session 50 left it behind): the
  # next visit starts it from its warm start, which has the budget already, so it trains no
  # chunk and writes DONE; that visit's return, folded in, brings the DONE.
  os.remove(os.path.join(seed_dir, "DONE"))
  visit2b = str(tmp_path / "visit2b")
  result = run_sweep.run_sweep("toy:uniform", 1, visit2b, carried_root=carried)
  assert result["done"] == ["point_mass-uniform/seed_0"], result
  lines = []
  assert collect_sweep.collect(visit2b, carried, out=lines.append) == 1
  assert os.path.isfile(os.path.join(seed_dir, "DONE")) and "; DONE" in lines[0], lines
  assert "warm start not returned (finished: the carried one stays)" in lines[0], lines
  assert [s for s, _ in _rows(os.path.join(seed_dir, "episodes.csv"))] == [256, 512]

  # Visit 3: nothing left to run.
  result = run_sweep.run_sweep("toy:uniform", 1, str(tmp_path / "visit3"), carried_root=carried,
                               launcher=lambda *a, **k: pytest.fail("launched"))
  assert result["skipped"] == ["point_mass-uniform/seed_0"]
  # A population job starts every member from its own warm start, or none: seed 1 has none.
  os.remove(os.path.join(seed_dir, "DONE"))
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 2, str(tmp_path / "visit4"), carried_root=carried,
                               population=True, launcher=lambda *a, **k: pytest.fail("launched"),
                               out=lines.append)
  assert result["failed"] and "a population starts all its members from theirs" in lines[-2]
  # Seeds 1 and 2 as a population beside seed 0: each from its own warm start, in seed order.
  for seed in (1, 2):
    other = os.path.join(carried, "toy", "point_mass-uniform", "seed_%d" % seed)
    shutil.copytree(seed_dir, other)
    with open(os.path.join(other, "experiment.json")) as f:
      record = json.load(f)
    record["seed"] = seed
    with open(os.path.join(other, "experiment.json"), "w") as f:
      json.dump(record, f)
  launched = []
  def launcher(argv, log_path, env):
    launched.append(argv)
    return subprocess.CompletedProcess(argv, 1, "", "stand-in")
  lines = []
  run_sweep.run_sweep("toy:uniform", 2, str(tmp_path / "visit5"), carried_root=carried,
                      population=True, first_seed=1, launcher=launcher, out=lines.append)
  assert "2 seeds (1-2)" in lines[0], lines
  assert len(launched) == 1, lines
  argv = launched[0]
  assert "--seed=1" in argv and "--num_seeds=2" in argv, argv
  warm = [os.path.join(carried, "toy", "point_mass-uniform", "seed_%d" % s, "warm_start.npz")
          for s in (1, 2)]
  assert "--warm_start=" + ",".join(warm) in argv, argv


def test_collect_says_when_nothing_was_returned(tmp_path):
  with pytest.raises(FileNotFoundError, match="no returned sweep root"):
    collect_sweep.collect(str(tmp_path / "missing"), str(tmp_path / "into"))


def test_a_returned_pack_is_read_whole_or_in_parts(tmp_path):
  """--returned may be the folder the device suite's pack came back in (runs.tar.gz, or the
  15 MB parts a pack over the 16 MiB return limit travels in)."""
  import tarfile  # pylint: disable=import-outside-toplevel
  visit = tmp_path / "visit"
  _write(str(visit / "sweeps/toy/run_a/seed_0/episodes.csv"), [(100, 1.0, 0), (200, 2.0, 1)])
  (visit / "other.log").write_text("not a sweep")
  back = tmp_path / "back"
  back.mkdir()
  with tarfile.open(back / "runs.tar.gz", "w:gz") as tar:
    tar.add(visit / "sweeps", arcname="./sweeps")
    tar.add(visit / "other.log", arcname="./other.log")
  data = (back / "runs.tar.gz").read_bytes()
  with collect_sweep.sweep_root(str(back)) as (root, shown_as):
    assert os.path.isfile(os.path.join(root, "toy/run_a/seed_0/episodes.csv"))
    assert shown_as == str(back / "runs.tar.gz") + ":sweeps"
    assert collect_sweep.collect(root, str(tmp_path / "into1"), out=lambda *_: None,
                                 shown_as=shown_as) == 1
  assert not os.path.exists(root)  # unpacked for the call only
  visits = (tmp_path / "into1/toy/run_a/seed_0/visits.txt").read_text()
  assert "back/runs.tar.gz:sweeps/toy/run_a/seed_0: 0 -> 200 env steps" in visits, visits
  # In parts: joined in order.
  os.remove(back / "runs.tar.gz")
  for k, name in enumerate(("partaa", "partab", "partac")):
    (back / ("runs.tar.gz." + name)).write_bytes(data[k * len(data) // 3:(k + 1) * len(data) // 3])
  with collect_sweep.sweep_root(str(back)) as (root, _):
    assert collect_sweep.collect(root, str(tmp_path / "into2"), out=lambda *_: None) == 1
  assert _rows(str(tmp_path / "into2/toy/run_a/seed_0/episodes.csv")) == [(100, 1.0), (200, 2.0)]
  # A part missing: said, not a half-collected visit.
  os.remove(back / "runs.tar.gz.partab")
  with pytest.raises(ValueError, match="does not unpack"):
    with collect_sweep.sweep_root(str(back)):
      pass
  # A sweep root is used as it is.
  with collect_sweep.sweep_root(str(visit / "sweeps")) as (root, shown_as):
    assert (root, shown_as) == (str(visit / "sweeps"), "")


def test_the_visit_line_says_the_steps_trained_not_only_the_last_evaluation(tmp_path):
  """A run stopped between evaluations trained past its last episodes.csv row; its chunk log
  says how far, and the visit line gives both."""
  visit = tmp_path / "visit"
  seed = visit / "toy/run_a/seed_0"
  _write(str(seed / "episodes.csv"), [(100, 1.0, 0), (200, 2.0, 1)])
  _write(str(seed / "chunks.csv"), [(100, 1.0, 0), (200, 2.0, 0), (300, 3.0, 0)])
  lines = []
  assert collect_sweep.collect(str(visit), str(tmp_path / "into"), out=lines.append) == 1
  assert "run_a/seed_0: 0 -> 300 env steps (last evaluated at 200)" in lines[0], lines
  # The next visit goes on from 300.
  _write(str(seed / "episodes.csv"), [(400, 4.0, 1)])
  _write(str(seed / "chunks.csv"), [(400, 4.0, 0)])
  lines = []
  collect_sweep.collect(str(visit), str(tmp_path / "into"), out=lines.append)
  assert "run_a/seed_0: 300 -> 400 env steps;" in lines[0], lines


def test_a_run_copied_from_its_twin_says_so(tmp_path):
  """A run run_sweep copied from the same experiment in another sweep comes back finished with
  no warm start of its own: the visit line names the source and wants none."""
  visit = tmp_path / "visit"
  seed = visit / "aux_tasks/lift-handcrafted/seed_0"
  _write(str(seed / "episodes.csv"), [(100, 1.0, 0), (200, 2.0, 1)])
  (seed / "DONE").write_text(json.dumps({"summary": {"env_steps": 200},
                                         "copied_from": "runs/x/inputs/lift-state/seed_0"}))
  lines = []
  assert collect_sweep.collect(str(visit), str(tmp_path / "into"), out=lines.append) == 1
  assert ("warm start none (finished); DONE (copied from runs/x/inputs/lift-state/seed_0, the "
          "same experiment)") in lines[0], lines
  assert os.path.isfile(tmp_path / "into/aux_tasks/lift-handcrafted/seed_0/DONE")
  # Later packs return it again, finished and unchanged: folded, it writes no visit line.
  lines = []
  assert collect_sweep.collect(str(visit), str(tmp_path / "into"), out=lines.append) == 0
  assert lines == ["aux_tasks/lift-handcrafted/seed_0: unchanged (finished before this visit)"]
  with open(tmp_path / "into/aux_tasks/lift-handcrafted/seed_0/visits.txt") as f:
    assert len(f.read().splitlines()) == 1
