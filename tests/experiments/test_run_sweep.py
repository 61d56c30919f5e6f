"""The sweep runner: real point_mass runs (finish, resume, skip) and failure bookkeeping."""

import csv
import json
import os
import signal
import subprocess
import sys

import pytest

from tests.experiments._load import load

run_sweep = load("run_sweep")
TOY_STEPS = 512  # the toy sweep's budget: two chunks of 256 env steps


def _never(argv, log_path, env=None):
  raise AssertionError("launched %s" % argv)


def _steps(workdir):
  with open(os.path.join(workdir, "episodes.csv")) as f:
    return [int(r["env_steps"]) for r in csv.DictReader(f)]


def test_toy_sweep_finishes_resumes_and_skips(tmp_path, monkeypatch):
  monkeypatch.setenv("JAX_PLATFORMS", "cpu")
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax_cache"))
  monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
  root = str(tmp_path / "sweeps")
  uniform = os.path.join(root, "toy", "point_mass-uniform", "seed_0")
  improved = os.path.join(root, "toy", "point_mass-sacq_improved", "seed_0")
  # An interrupted run: train_agent checkpoints and stops after its first chunk.
  result = run_sweep.run_sweep("toy:uniform", 1, root, extra_flags=["--stop_after_s=0.001"])
  assert result["incomplete"] == ["point_mass-uniform/seed_0"] and not result["done"]
  assert not os.path.exists(os.path.join(uniform, "DONE"))
  assert _steps(uniform) == [256]
  # A flag the resume would ignore (experiment.json keeps the spec it started with) is refused.
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 1, root, extra_flags=["--override=batch_size=16"],
                               launcher=_never, out=lines.append)
  assert result["failed"] == ["point_mass-uniform/seed_0"]
  assert "--override adds ['batch_size=16']" in lines[1] and "new --root" in lines[1]
  assert not os.path.exists(os.path.join(uniform, "DONE"))
  os.remove(os.path.join(root, "toy", "failed.json"))

  # The whole sweep: the interrupted run resumes, the other starts; both finish.
  result = run_sweep.run_sweep("toy", 1, root)
  assert sorted(result["done"]) == ["point_mass-sacq_improved/seed_0",
                                    "point_mass-uniform/seed_0"], result
  with open(os.path.join(uniform, "train_agent.log")) as f:
    assert "resumed from %s at 256 env steps" % uniform in f.read()
  assert _steps(uniform) == [256, 512] and _steps(improved) == [256, 512]
  for workdir in (uniform, improved):
    with open(os.path.join(workdir, "DONE")) as f:
      done = json.load(f)
    assert done["summary"]["env_steps"] >= TOY_STEPS
    assert "--workdir=" + workdir in done["flags"]
  assert not os.path.exists(os.path.join(root, "toy", "failed.json"))

  # A re-run skips both without launching anything.
  result = run_sweep.run_sweep("toy", 1, root, launcher=_never)
  assert result["skipped"] == ["point_mass-uniform/seed_0", "point_mass-sacq_improved/seed_0"]
  assert not result["done"] and not result["failed"]


def _fake(returncodes, steps):
  calls = []

  def launcher(argv, log_path, env=None):
    calls.append(argv)
    code = returncodes[len(calls) - 1]
    out = json.dumps({"env_steps": steps}) if code == 0 else ""
    return subprocess.CompletedProcess(argv, code, stdout=out, stderr="boom %d" % len(calls))

  return launcher, calls


def test_failures_are_recorded_and_cleared(tmp_path):
  root = str(tmp_path)
  failed_path = os.path.join(root, "toy", "failed.json")
  launcher, calls = _fake([1, 1], TOY_STEPS)
  result = run_sweep.run_sweep("toy", 1, root, launcher=launcher)
  assert len(calls) == 2 and len(result["failed"]) == 2  # the sweep went on
  with open(failed_path) as f:
    failed = json.load(f)
  assert set(failed) == {"point_mass-uniform/seed_0", "point_mass-sacq_improved/seed_0"}
  assert failed["point_mass-uniform/seed_0"]["stderr_tail"] == "boom 1"

  launcher, calls = _fake([1], TOY_STEPS)
  run_sweep.run_sweep("toy", 1, root, launcher=launcher, stop_on_error=True)
  assert len(calls) == 1

  # Success clears the entry; a run short of the budget stays unfinished.
  launcher, calls = _fake([0, 0], TOY_STEPS)
  result = run_sweep.run_sweep("toy", 1, root, launcher=launcher)
  assert len(result["done"]) == 2
  with open(failed_path) as f:
    assert json.load(f) == {}
  launcher, calls = _fake([0, 0], 100)
  result = run_sweep.run_sweep("toy", 1, root, budget_env_steps=1024, launcher=launcher)
  assert len(calls) == 2 and "--total_env_steps=1024" in calls[0]  # a bigger budget re-runs
  assert len(result["incomplete"]) == 2 and not result["failed"]


def test_dry_run_launches_nothing(tmp_path):
  lines = []
  result = run_sweep.run_sweep("scheduling:8", 2, str(tmp_path), dry_run=True, launcher=_never,
                               out=lines.append)
  assert not any(result.values())
  assert lines[0].startswith("sweep scheduling:8: 2 runs x 2 seeds = 4 jobs")
  assert sum("--representation_size=4" in l for l in lines) == 4
  assert not os.listdir(str(tmp_path))


def test_parallel_jobs_run_at_once_with_a_memory_share(tmp_path, monkeypatch):
  import threading  # pylint: disable=import-outside-toplevel
  monkeypatch.delenv("XLA_PYTHON_CLIENT_MEM_FRACTION", raising=False)
  monkeypatch.delenv("XLA_PYTHON_CLIENT_PREALLOCATE", raising=False)
  both_in_flight = threading.Barrier(2, timeout=30)  # breaks (BrokenBarrierError) if serial
  seen = []

  def launcher(argv, log_path, env):
    seen.append((env["XLA_PYTHON_CLIENT_MEM_FRACTION"], env["XLA_PYTHON_CLIENT_PREALLOCATE"]))
    both_in_flight.wait()
    return subprocess.CompletedProcess(argv, 0, stdout=json.dumps({"env_steps": TOY_STEPS}),
                                       stderr="")

  result = run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=launcher, parallel=2)
  assert sorted(result["done"]) == ["point_mass-sacq_improved/seed_0",
                                    "point_mass-uniform/seed_0"]
  assert seen == [("0.350", "false")] * 2  # memory as needed, up to 0.7 / 2
  # Finished jobs are skipped in parallel mode too.
  result = run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=_never, parallel=2)
  assert len(result["skipped"]) == 2
  with pytest.raises(ValueError, match="parallel"):
    run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=_never, parallel=0)


def test_population_jobs_train_the_seeds_of_a_run_together(tmp_path, monkeypatch):
  monkeypatch.setenv("JAX_PLATFORMS", "cpu")
  monkeypatch.setenv("JAX_COMPILATION_CACHE_DIR", str(tmp_path / "jax_cache"))
  monkeypatch.setenv("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")
  root = str(tmp_path / "sweeps")
  run_dir = os.path.join(root, "toy", "point_mass-uniform")
  seeds = [os.path.join(run_dir, "seed_%d" % k) for k in (0, 1)]
  result = run_sweep.run_sweep("toy:uniform", 2, root, extra_flags=["--stop_after_s=0.001"],
                               population=True)
  assert result["incomplete"] == ["point_mass-uniform/seed_0", "point_mass-uniform/seed_1"]
  assert [_steps(w) for w in seeds] == [[256], [256]]
  result = run_sweep.run_sweep("toy:uniform", 2, root, population=True)
  assert result["done"] == ["point_mass-uniform/seed_0", "point_mass-uniform/seed_1"], result
  with open(os.path.join(run_dir, "train_agent.log")) as f:
    log = f.read()
  assert "--num_seeds=2" in log and "resumed from %s, %s at 256 env steps" % tuple(seeds) in log
  for k, workdir in enumerate(seeds):
    assert _steps(workdir) == [256, 512]
    with open(os.path.join(workdir, "DONE")) as f:
      done = json.load(f)
    assert done["summary"]["env_steps"] >= TOY_STEPS
    with open(os.path.join(workdir, "experiment.json")) as f:
      assert json.load(f)["seed"] == k
  result = run_sweep.run_sweep("toy:uniform", 2, root, launcher=_never, population=True)
  assert result["skipped"] == ["point_mass-uniform/seed_0", "point_mass-uniform/seed_1"]
  # A third seed cannot join the two finished ones in a population job: reported, not run.
  result = run_sweep.run_sweep("toy:uniform", 3, root, launcher=_never, population=True)
  assert len(result["failed"]) == 3
  with open(os.path.join(root, "toy", "failed.json")) as f:
    failed = json.load(f)
  assert "seeds [0, 1] are done and [2] are not" in failed["point_mass-uniform/seeds_0-2"]["reason"]


def test_missing_ranges_lists_each_needed_range_once(tmp_path):
  root = str(tmp_path / "reps")
  # No MONet checkpoint: nothing to compute a range from (check_run reports the checkpoint).
  assert run_sweep.missing_ranges("scheduling:lift", root) == []
  os.makedirs(os.path.join(root, "monet"))
  with open(os.path.join(root, "monet", "range_small.json"), "w") as f:
    f.write("{}")
  # 4 tasks read the Small range (there); 8, 16 and 32 the Medium one (2 x 4 runs, listed once).
  assert run_sweep.missing_ranges("scheduling:lift", root) == [
      ("monet", "medium", os.path.join(root, "monet"))]
  # Untrained models need no checkpoint: their ranges are listed per size directory.
  assert run_sweep.missing_ranges("aux_tasks:lift:random_projection", root) == [
      ("random_projection", "small", os.path.join(root, "random_projection_small")),
      ("random_projection", "medium", os.path.join(root, "random_projection_medium"))]


def test_a_registered_representation_joins_the_studies(tmp_path, monkeypatch):
  """--extra_representations: a model of one's own (examples/custom_representation.py, found
  through $REPMATTERS_REPRESENTATIONS as a launched train_agent would) in the aux_tasks study."""
  from repmatters.representations import registry
  repo = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
  monkeypatch.setenv(registry.ENV_VAR, os.path.join(repo, "examples", "custom_representation.py"))
  registry.load_plugins(force=True)
  try:
    extra = ["linear_autoencoder"]
    _, runs = run_sweep.sweeps.resolve("aux_tasks:lift:linear_autoencoder", extra)
    assert [r.name for r in runs] == ["lift-linear_autoencoder-small", "lift-linear_autoencoder-medium"]
    root = str(tmp_path / "reps")
    # A trained model with a model per size: <root>/<name>_<size>, and check_run asks for it.
    assert runs[0].representation_dir(root) == os.path.join(root, "linear_autoencoder_small")
    problems = run_sweep.sweeps.check_run(runs[0], root, check_files=True)
    assert len(problems) == 1 and "train_representation.py --model=linear_autoencoder" in problems[0]
    os.makedirs(os.path.join(root, "linear_autoencoder_small"))
    assert ("linear_autoencoder", "small", os.path.join(root, "linear_autoencoder_small")) in \
        run_sweep.missing_ranges("aux_tasks:lift:small", root, extra)
    # The paper's runs are all still there, and the inputs study has the new model too.
    assert len(run_sweep.sweeps.registry(extra)["aux_tasks"].runs) == 3 * (2 + 6 * 2)
    assert len(run_sweep.sweeps.registry(extra)["inputs"].runs) == 3 * (2 + 6 * 3)
    with pytest.raises(ValueError, match="in the studies already"):
      run_sweep.sweeps.resolve("aux_tasks", ["monet"])
    with pytest.raises(ValueError, match="unknown representation"):
      run_sweep.sweeps.resolve("aux_tasks", ["no_such_model"])
  finally:
    registry.remove("linear_autoencoder")


def test_last_summary_skips_what_libraries_print_before_it():
  stdout = ("Failed to import warp: No module named 'warp'\n"
            + json.dumps({"first": 1}, indent=1) + "\nlog line\n"
            + json.dumps({"env_steps": 512, "nested": {"a": 1}}, indent=1) + "\n")
  assert run_sweep.last_summary(stdout) == {"env_steps": 512, "nested": {"a": 1}}
  assert run_sweep.last_summary(json.dumps({"env_steps": 1})) == {"env_steps": 1}
  assert run_sweep.last_summary("no summary, the run failed\n") is None


def _checkpointed(root, argv_extra=(), step="256"):
  """The toy uniform run's seed_0 workdir with a checkpoint folder (`step`: a saved step's;
  None: empty) and the experiment.json train_agent would record for argv + argv_extra."""
  _, runs = run_sweep.sweeps.resolve("toy:uniform")
  workdir = os.path.join(root, "toy", runs[0].name, "seed_0")
  argv = runs[0].train_flags(0, run_sweep.sweeps.toy.BUDGET, workdir) + list(argv_extra)
  from repmatters.agents import experiment  # pylint: disable=import-outside-toplevel
  experiment.write_spec(workdir, run_sweep.launch_spec(argv, 0))
  os.makedirs(os.path.join(workdir, "checkpoints", *([step] if step else [])))
  return workdir


def test_a_resume_that_would_ignore_new_flags_is_refused(tmp_path):
  root = str(tmp_path)
  workdir = _checkpointed(root)
  # The same spec (other flags, e.g. --stop_after_s, are each launch's own) resumes.
  launcher, calls = _fake([0], 100)
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 1, root, extra_flags=["--stop_after_s=5"],
                               launcher=launcher, out=lines.append)
  assert len(calls) == 1 and result["incomplete"] and lines[1].endswith(": resuming")
  # Another config override, another env count: nothing launched, nothing recorded as applied.
  for kwargs, change in (({"extra_flags": ["--override=batch_size=16"]},
                          "--override adds ['batch_size=16']"),
                         ({"num_envs": 16}, "--num_envs=16 (it was started with 8)")):
    lines = []
    result = run_sweep.run_sweep("toy:uniform", 1, root, launcher=_never, out=lines.append,
                                 **kwargs)
    assert result["failed"] == ["point_mass-uniform/seed_0"], lines
    assert "FAILED (cannot run: %s has a checkpoint of another spec" % workdir in lines[1]
    assert change in lines[1] and "use a new --root" in lines[1]
    with open(os.path.join(root, "toy", "failed.json")) as f:
      assert change in json.load(f)["point_mass-uniform/seed_0"]["reason"]
  assert not os.path.exists(os.path.join(workdir, "DONE"))
  # A finished run is still skipped, with a note that it trained with another spec.
  with open(os.path.join(workdir, "DONE"), "w") as f:
    json.dump({"summary": {"env_steps": TOY_STEPS}}, f)
  lines = []
  result = run_sweep.run_sweep("toy:uniform", 1, root, extra_flags=["--override=batch_size=16"],
                               launcher=_never, out=lines.append)
  assert result["skipped"] and "done, skipped" in lines[1] and "batch_size=16" in lines[1]


def test_an_empty_checkpoints_folder_starts_afresh(tmp_path):
  root = str(tmp_path)
  _checkpointed(root, step=None)
  launcher, calls = _fake([0], 100)
  lines = []
  run_sweep.run_sweep("toy:uniform", 1, root, extra_flags=["--override=batch_size=16"],
                      launcher=launcher, out=lines.append)
  assert len(calls) == 1 and lines[1].endswith(": starting"), lines


def test_a_failed_run_prints_its_error_line(tmp_path):
  stderr = ("Traceback (most recent call last):\n  File \"config.py\", line 148\n"
            "ValueError: unknown config field 'nosuch'\nW1220 orbax: a warning at exit\n")

  def launcher(argv, log_path, env=None):
    return subprocess.CompletedProcess(argv, 1, stdout="", stderr=stderr)

  lines = []
  run_sweep.run_sweep("toy:uniform", 1, str(tmp_path), launcher=launcher, out=lines.append)
  assert "FAILED (train_agent exit code 1: ValueError: unknown config field 'nosuch')" in lines[2]
  # An absl usage error ends with its message; a flag parsing error's is the FATAL line.
  assert run_sweep.last_error("usage text\n\n--num_seeds must be >= 1, got 0\n") == \
      "--num_seeds must be >= 1, got 0"
  assert run_sweep.last_error("FATAL Flags parsing error: flag --num_envs=abc\n"
                              "Pass --helpshort or --helpfull to see help on flags.\n") == \
      "FATAL Flags parsing error: flag --num_envs=abc"


def test_no_seeds_is_a_usage_error(tmp_path):
  with pytest.raises(ValueError, match="seeds must be >= 1"):
    run_sweep.run_sweep("toy", 0, str(tmp_path), launcher=_never)
  from tests.experiments._load import EXPERIMENTS, ROOT  # pylint: disable=import-outside-toplevel
  res = subprocess.run([sys.executable, os.path.join(EXPERIMENTS, "run_sweep.py"), "--sweep=toy",
                        "--seeds=0", "--root=%s" % tmp_path], cwd=ROOT, capture_output=True,
                       text=True, timeout=120)
  assert res.returncode == 1 and "--seeds must be >= 1" in res.stderr + res.stdout


def test_ctrl_c_launches_no_further_job_and_keeps_the_interrupted_one(tmp_path):
  # The terminal's Ctrl-C reaches the sweep and its train_agent together: the child saves and
  # exits 130; the sweep records it as incomplete (it resumes) and starts no other job.
  calls = []

  def launcher(argv, log_path, env=None):
    calls.append(argv)
    os.kill(os.getpid(), signal.SIGINT)
    summary = {"env_steps": 256, "stopped_by": "SIGINT"}
    return subprocess.CompletedProcess(argv, 130, stdout=json.dumps(summary), stderr="")

  lines = []
  before = signal.getsignal(signal.SIGINT)  # (SIG_IGN where pytest started in the background)
  result = run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=launcher, out=lines.append)
  assert len(calls) == 1 and result["stopped_by"] == "SIGINT"
  assert len(result["incomplete"]) == 1 and not result["failed"] and not result["done"]
  assert "interrupted, checkpoint saved, at 256 env steps (resumes next time)" in lines[2]
  assert "stopped by SIGINT" in lines[-1]
  assert not os.path.exists(os.path.join(str(tmp_path), "toy", run_sweep.FAILED_FILE))
  assert signal.getsignal(signal.SIGINT) is before  # the handler is given back


def test_a_job_the_passed_on_sigterm_killed_while_exiting_resumes(tmp_path):
  # A job that had saved and was exiting when the sweep passed its SIGTERM on dies of the signal
  # (-15, session 37): incomplete like the others, not failed.
  def launcher(argv, log_path, env=None):
    os.kill(os.getpid(), signal.SIGTERM)
    return subprocess.CompletedProcess(argv, -signal.SIGTERM, stdout="", stderr="")

  lines = []
  result = run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=launcher, out=lines.append)
  assert result["stopped_by"] == "SIGTERM" and len(result["incomplete"]) == 1
  assert not result["failed"], lines
  assert not os.path.exists(os.path.join(str(tmp_path), "toy", run_sweep.FAILED_FILE))
  # Without a SIGTERM to the sweep, such an exit is a failure.
  launcher2 = lambda argv, log_path, env=None: subprocess.CompletedProcess(  # noqa: E731
      argv, -signal.SIGTERM, stdout="", stderr="Terminated")
  result = run_sweep.run_sweep("toy", 1, str(tmp_path / "b"), launcher=launcher2,
                               out=lines.append)
  assert len(result["failed"]) == 2


def test_a_sigterm_to_the_sweep_is_passed_on_to_its_train_agents():
  child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
  with run_sweep._CHILDREN_LOCK:
    run_sweep._CHILDREN.add(child)
  try:
    run_sweep.pass_on("SIGINT")  # the terminal sends Ctrl-C to the children itself
    with pytest.raises(subprocess.TimeoutExpired):
      child.wait(timeout=0.5)
    run_sweep.pass_on("SIGTERM")
    assert child.wait(timeout=30) == -signal.SIGTERM
  finally:
    with run_sweep._CHILDREN_LOCK:
      run_sweep._CHILDREN.discard(child)
    child.kill()


def test_slices_of_two_sweeps_share_one_queue(tmp_path):
  """inputs:...,aux_tasks:... is one queue: each job in its own sweep's workdir, DONE there,
  a carried DONE of either sweep skipped, a run named twice run once."""
  root, carried = str(tmp_path / "sweeps"), tmp_path / "carried"
  finished = carried / "inputs" / "lift-pixels" / "seed_0"
  finished.mkdir(parents=True)
  (finished / "DONE").write_text(json.dumps({"summary": {"env_steps": 1000}}))
  launcher, calls = _fake([0, 0], 1000)
  lines = []
  result = run_sweep.run_sweep(
      "inputs:lift-state,aux_tasks:lift-none,inputs:lift-pixels,inputs:lift-state", 1,
      root, budget_env_steps=1000, num_envs=16, launcher=launcher, parallel=2,
      carried_root=str(carried), out=lines.append)
  assert "3 runs x 1 seeds = 3 jobs, 1000 env steps x 16 envs each, 2 at once" in lines[0], lines
  assert sorted(result["done"]) == ["aux_tasks/lift-none/seed_0", "inputs/lift-state/seed_0"]
  assert result["skipped"] == ["inputs/lift-pixels/seed_0"], result
  workdirs = sorted(a for argv in calls for a in argv if a.startswith("--workdir="))
  assert workdirs == ["--workdir=" + os.path.join(root, "aux_tasks", "lift-none", "seed_0"),
                      "--workdir=" + os.path.join(root, "inputs", "lift-state", "seed_0")]
  for sweep, run in (("inputs", "lift-state"), ("aux_tasks", "lift-none")):
    with open(os.path.join(root, sweep, run, "seed_0", "DONE")) as f:
      assert json.load(f)["summary"]["env_steps"] == 1000
  assert any(l.startswith("[1/3] inputs/lift-state/seed_0: done in") for l in lines), lines
  # One sweep's slices keep the plain names.
  launcher, calls = _fake([0, 0], TOY_STEPS)
  result = run_sweep.run_sweep("toy:uniform,toy:sacq_improved", 1, str(tmp_path / "toy"),
                               launcher=launcher)
  assert sorted(result["done"]) == ["point_mass-sacq_improved/seed_0", "point_mass-uniform/seed_0"]


def _finish(workdir, steps):
  """What a finished run leaves: its CSVs, spec record, DONE (and a checkpoint-sized extra)."""
  os.makedirs(workdir, exist_ok=True)
  for name, text in (("episodes.csv", "env_steps,success\n%d,0.5\n" % steps),
                     ("chunks.csv", "env_steps\n%d\n" % steps),
                     ("experiment.json", "{}"), ("warm_start.npz", "weights")):
    with open(os.path.join(workdir, name), "w") as f:
      f.write(text)
  run_sweep.write_json(os.path.join(workdir, "DONE"), {"summary": {"env_steps": steps}})


def test_the_same_experiment_in_two_sweeps_trains_once(tmp_path):
  """aux_tasks' lift-handcrafted is inputs' lift-state (the same train_agent flags but the
  workdir): in one queue the later one waits and takes the first one's results once it is
  done; alone, it takes a finished twin's results (here or carried) instead of training."""
  root = str(tmp_path / "sweeps")
  state = os.path.join(root, "inputs", "lift-state", "seed_0")
  handcrafted = os.path.join(root, "aux_tasks", "lift-handcrafted", "seed_0")
  kwargs = dict(budget_env_steps=1000, num_envs=16, parallel=2)

  def launcher(argv, log_path, env=None):  # a run that stops short of its budget
    calls.append(argv)
    return subprocess.CompletedProcess(argv, 0, stdout=json.dumps({"env_steps": 500}), stderr="")

  calls, lines = [], []
  spec = "inputs:lift-state,aux_tasks:lift-handcrafted,aux_tasks:lift-none"
  result = run_sweep.run_sweep(spec, 1, root, launcher=launcher, out=lines.append, **kwargs)
  assert sorted(a for argv in calls for a in argv if a.startswith("--workdir=")) == [
      "--workdir=" + os.path.join(root, "aux_tasks", "lift-none", "seed_0"),
      "--workdir=" + state]
  assert sorted(result["incomplete"]) == ["aux_tasks/lift-handcrafted/seed_0",
                                          "aux_tasks/lift-none/seed_0", "inputs/lift-state/seed_0"]
  assert ("[2/3] aux_tasks/lift-handcrafted/seed_0: the same experiment as "
          "inputs/lift-state/seed_0: not done yet, so nothing to copy (resumes next time)") in lines
  assert not os.path.exists(handcrafted)
  # The dry run says so too, and launches nothing.
  lines = []
  run_sweep.run_sweep(spec, 1, root, launcher=_never, out=lines.append, dry_run=True, **kwargs)
  assert any(l.endswith("the same experiment as inputs/lift-state/seed_0: copied from it once "
                        "it is done") for l in lines), lines
  # The state run finishes (here its records stand in): the twin copies them, nothing trains.
  _finish(state, 1000)
  lines = []
  result = run_sweep.run_sweep("aux_tasks:lift-handcrafted", 1, root, launcher=_never,
                               out=lines.append, **kwargs)
  assert result["skipped"] == ["lift-handcrafted/seed_0"], result
  assert lines[1] == ("[1/1] lift-handcrafted/seed_0: done as %s (the same experiment), copied"
                      % state), lines
  assert sorted(os.listdir(handcrafted)) == ["DONE", "chunks.csv", "episodes.csv",
                                             "experiment.json"]  # no warm start: it is done
  with open(os.path.join(handcrafted, "DONE")) as f:
    assert json.load(f) == {"summary": {"env_steps": 1000}, "copied_from": state}
  assert run_sweep.run_sweep("aux_tasks:lift-handcrafted", 1, root, launcher=_never,
                             **kwargs)["skipped"] == ["lift-handcrafted/seed_0"]
  # A carried twin serves as well; a shorter one than the budget does not.
  carried = str(tmp_path / "carried")
  _finish(os.path.join(carried, "inputs", "lift-state", "seed_0"), 1000)
  result = run_sweep.run_sweep("aux_tasks:lift-handcrafted", 1, str(tmp_path / "fresh"),
                               launcher=_never, carried_root=carried, **kwargs)
  assert result["skipped"] == ["lift-handcrafted/seed_0"], result
  calls = []
  run_sweep.run_sweep("aux_tasks:lift-handcrafted", 1, str(tmp_path / "fresh2"), launcher=launcher,
                      carried_root=carried, budget_env_steps=2000, num_envs=16)
  assert len(calls) == 1


@pytest.mark.parametrize("spec, message", [("inputs:lift:small,", "empty slice"),
                                           ("inputs:lift:small,nope:lift", "unknown sweep"),
                                           ("inputs:lift:small,aux_tasks:nope", "unknown slice")])
def test_a_bad_part_of_a_slice_list_is_refused(spec, message):
  with pytest.raises(ValueError, match=message):
    run_sweep.run_sweep(spec, 1, "/nonexistent", launcher=_never)


def test_a_sweep_deadline_is_shared_by_jobs_that_start_late(tmp_path, monkeypatch):
  """--stop_after_s is the sweep's: a job launched later gets what is left of it, and none
  starts with less than --min_job_s left."""
  clock = [1000.0]
  monkeypatch.setattr(run_sweep.time, "time", lambda: clock[0])
  calls = []

  def launcher(argv, log_path, env=None):  # each job takes 300 s of the clock, then stops early
    calls.append(argv)
    clock[0] += 300.0
    return subprocess.CompletedProcess(argv, 0, stdout=json.dumps({"env_steps": 256}), stderr="")

  lines = []
  result = run_sweep.run_sweep("toy", 2, str(tmp_path), launcher=launcher, out=lines.append,
                               stop_after_s=700.0, min_job_s=150.0)
  stops = [[a for a in argv if a.startswith("--stop_after_s=")] for argv in calls]
  assert stops == [["--stop_after_s=700"], ["--stop_after_s=400"]], stops
  # 100 s left for the third and fourth: not started, and they resume next time.
  assert len(result["incomplete"]) == 4 and not result["failed"], result
  assert sum("not started, 100 s left of the sweep's 700 s" in l for l in lines) == 2, lines
  with pytest.raises(ValueError, match="stop_after_s and min_job_s must be >= 0"):
    run_sweep.run_sweep("toy", 1, str(tmp_path), launcher=_never, stop_after_s=-1.0)
