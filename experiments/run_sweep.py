"""Runs a sweep of experiments/sweeps (or a slice of it) over seeds, one train_agent per run.

  python experiments/run_sweep.py --sweep=inputs:lift --seeds=3 --root=runs/sweeps
  python experiments/run_sweep.py --sweep=scheduling:lift --seeds=2 --parallel=4
  python experiments/run_sweep.py --sweep=inputs:lift:small,aux_tasks:lift:small --parallel=7
  python experiments/run_sweep.py --list

Each (run, seed) trains in its own subprocess in <root>/<sweep>/<run>/seed_<k> (with
--population, all seeds of a run train in one subprocess as one program (a population),
each still writing its own seed_<k> workdir). A finished run
gets a DONE file (JSON: flags, budget, final summary) and is skipped later unless the budget
grew; an interrupted one resumes from its checkpoint (train_agent resumes on the same workdir).
Ctrl-C (or SIGTERM, which is passed on to the running train_agents) launches no further job:
the running ones save and stop, and the sweep exits with the signal's code (130 / 143).
Failures go to <root>/<sweep>/failed.json and the sweep goes on unless --stop_on_error.
--carried_root=DIR continues runs across machines: DIR/<sweep>/<run>/seed_<k> holds what an
earlier visit returned (experiments/collect_sweep.py folds a visit in): its warm_start.npz
starts a job that has no checkpoint here (a population job: each member from its own), and
its DONE skips a finished one. --first_seed=K starts the seeds at K (say seeds 1-2 as a
population beside a seed 0 that ran alone: --first_seed=1 --seeds=2 --population).
Several slices, comma-separated, make one queue: a job slot that one slice's finished run frees
goes to the next slice's run at once (their workdirs and DONE files stay per sweep; job names
then start with the sweep's name, e.g. aux_tasks/lift-none/seed_0).
A run that is another sweep's run under a second name (the same train_agent flags but the
workdir, e.g. aux_tasks' lift-handcrafted and inputs' lift-state, or scheduling's 4- and
32-task improved-scheduler runs and aux_tasks' MONet Small and Medium) trains once: when the
other is done (under --root or --carried_root), its CSVs, experiment.json and DONE (which then
names the source) are copied in; in one queue, the later of the two waits for the first.
--parallel=N runs N jobs at once on this machine's GPU; start the CUDA MPS daemon first
(`nvidia-cuda-mps-control -d`) so their kernels overlap (measured on an H100, BUILD_NOTES.md:
three 256-env MPO runs gave 21k env-steps/s together against 14.8k for one alone).
"""

import concurrent.futures
import dataclasses
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from absl import app, flags

HERE = os.path.dirname(os.path.abspath(__file__))
if HERE not in sys.path:
  sys.path.insert(0, HERE)
import sweeps  # noqa: E402  pylint: disable=wrong-import-position
from repmatters import stop_signals  # noqa: E402  pylint: disable=wrong-import-position

TRAIN_AGENT = os.path.join(HERE, "train_agent.py")
DONE_FILE = "DONE"
WARM_START_FILE = "warm_start.npz"  # experiments/export_warm_start.py's default name
FAILED_FILE = "failed.json"
LOG_FILE = "train_agent.log"
# train_agent's exit codes after a Ctrl-C / SIGTERM stop (it saved: the run resumes).
INTERRUPTED_CODES = (stop_signals.exit_code("SIGINT"), stop_signals.exit_code("SIGTERM"))
_CHILDREN = set()  # the train_agent processes `launch` is waiting on
_CHILDREN_LOCK = threading.Lock()

FLAGS = flags.FLAGS


def read_json(path: str, default=None):
  if not os.path.exists(path):
    return default
  with open(path) as f:
    return json.load(f)


def write_json(path: str, value) -> None:
  tmp = path + ".tmp"
  with open(tmp, "w") as f:
    json.dump(value, f, indent=1, sort_keys=True)
  os.replace(tmp, path)


def last_summary(stdout: str) -> Optional[Dict]:
  """train_agent's final JSON summary (the last top-level {...} block of its stdout)."""
  start = stdout.rfind("\n{")
  start = 0 if start < 0 and stdout.startswith("{") else start + 1
  try:
    return json.loads(stdout[start:])
  except ValueError:
    return None


def launch(argv: Sequence[str], log_path: str,
           env: Optional[Dict[str, str]] = None) -> subprocess.CompletedProcess:
  """train_agent in a subprocess (environment `env`, default ours); output appended to log_path."""
  child = subprocess.Popen([sys.executable, TRAIN_AGENT] + list(argv), stdout=subprocess.PIPE,
                           stderr=subprocess.PIPE, text=True, env=env)
  with _CHILDREN_LOCK:
    _CHILDREN.add(child)
  try:
    stdout, stderr = child.communicate()
  finally:
    with _CHILDREN_LOCK:
      _CHILDREN.discard(child)
  with open(log_path, "a") as f:
    f.write("$ %s\n%s\n%s\n" % (" ".join(argv), stdout, stderr))
  return subprocess.CompletedProcess(child.args, child.returncode, stdout, stderr)


def pass_on(signal_name: str) -> None:
  """Sends a SIGTERM that reached the sweep to the running train_agents (a terminal's Ctrl-C
  reaches them itself, with the whole process group; a second one would stop them unsaved)."""
  if signal_name != "SIGTERM":
    return
  with _CHILDREN_LOCK:
    for child in _CHILDREN:
      child.send_signal(signal.SIGTERM)


def has_checkpoint(workdir: str) -> bool:
  """Whether train_agent would resume in `workdir` (runner.has_checkpoint)."""
  from repmatters.agents import runner  # pylint: disable=g-import-not-at-top
  return runner.has_checkpoint(workdir)


# train_agent's multi-string flags of spec fields (repmatters.agents.experiment.Spec); its other
# spec flags have the fields' names.
MULTI_FLAGS = {"override": "overrides", "env_override": "env_overrides"}
FLAG_OF_FIELD = {field: name for name, field in MULTI_FLAGS.items()}


def launch_spec(argv: Sequence[str], seed: int):
  """The experiment spec train_agent builds from `argv` for seed `seed`; None where a value
  does not parse (train_agent reports it)."""
  from repmatters.agents import experiment  # pylint: disable=g-import-not-at-top
  defaults = experiment.Spec()
  values = {}
  for arg in argv:
    name, sep, value = arg[2:].partition("=")
    if not arg.startswith("--") or not sep:
      continue
    if name in MULTI_FLAGS:
      values.setdefault(MULTI_FLAGS[name], []).append(value)
    elif name == "cameras":
      values[name] = [c.strip() for c in value.split(",") if c.strip()]
    elif name == "representation_dims":
      try:
        values[name] = [int(d) for d in value.split(",") if d.strip()]
      except ValueError:
        return None
    elif name in defaults.__dict__ and name not in FLAG_OF_FIELD:
      try:
        values[name] = int(value) if isinstance(getattr(defaults, name), int) else value
      except ValueError:
        return None
  values["seed"] = seed
  return experiment.Spec(**values)


def spec_change(argv: Sequence[str], workdir: str, seed: int, ignore: Sequence[str] = (),
                any_record: bool = False) -> str:
  """What differs between the spec `workdir` resumes (its experiment.json, when it has a
  checkpoint, or with `any_record` whenever it has one) and the one `argv` asks for, as
  '--flag: ...' parts, leaving out the spec fields in `ignore`; '' when nothing would be
  ignored (no checkpoint, no record, or the same spec)."""
  if not any_record and not has_checkpoint(workdir):
    return ""
  from repmatters.agents import experiment  # pylint: disable=g-import-not-at-top
  try:
    stored = experiment.read_spec(workdir)
  except (ValueError, TypeError):
    return ""  # an unreadable record: train_agent reports it
  asked = launch_spec(argv, seed)
  if stored is None or asked is None:
    return ""
  # As train_agent compares them: the physics backend is each launch's own choice.
  recorded = dataclasses.replace(stored, physics=asked.physics).to_dict()
  changes = []
  for field, now in sorted(asked.to_dict().items()):
    was = recorded.get(field)
    if was == now or field in ignore:
      continue
    flag = "--" + FLAG_OF_FIELD.get(field, field)
    if isinstance(was, list) and isinstance(now, list):
      added = [x for x in now if x not in was]
      dropped = [x for x in was if x not in now]
      parts = (["adds %s" % added] if added else []) + (["drops %s" % dropped] if dropped else [])
      changes.append("%s %s" % (flag, ", ".join(parts) or "in another order"))
    else:
      changes.append("%s=%s (it was started with %s)" % (flag, now, was))
  return "; ".join(changes)


def last_error(stderr: str) -> str:
  """The error line of a failed train_agent's stderr: the last exception or FATAL line, else
  its last line (an absl usage error's message)."""
  lines = [line.strip() for line in stderr.splitlines() if line.strip()]
  for line in reversed(lines):
    if re.match(r"(FATAL\b|[\w.]*(Error|Exception|Interrupt)\b)", line):
      return line
  return lines[-1] if lines else ""


def is_done(workdir: str, budget: sweeps.Budget) -> bool:
  done = read_json(os.path.join(workdir, DONE_FILE))
  return bool(done) and done.get("summary", {}).get("env_steps", 0) >= budget.env_steps


def job_key(run, seeds: Sequence[int], sweep_name: str = "") -> str:
  """'run/seed_k' (one seed), 'run/seeds_0-2' (a population job's seeds); with `sweep_name`,
  'sweep/run/seed_k' (a queue of several sweeps' slices)."""
  prefix = sweep_name + "/" if sweep_name else ""
  if len(seeds) == 1:
    return "%s%s/seed_%d" % (prefix, run.name, seeds[0])
  return "%s%s/seeds_%d-%d" % (prefix, run.name, seeds[0], seeds[-1])


def experiment_of(argv: Sequence[str]) -> Tuple[str, ...]:
  """What a job trains whatever sweep it is in: its train_agent argv without the workdir (a
  run of one sweep can be another's, e.g. aux_tasks' lift-handcrafted and inputs' lift-state)."""
  return tuple(a for a in argv if not a.startswith("--workdir="))


def copy_finished(source: str, workdir: str) -> None:
  """A finished run's logs (CSVs), spec record and DONE into `workdir`, whose DONE names the
  source (no checkpoint or warm start: `workdir` is finished, not resumable)."""
  os.makedirs(workdir, exist_ok=True)
  for name in sorted(os.listdir(source)):
    if name.endswith(".csv") or name == "experiment.json":
      shutil.copy2(os.path.join(source, name), os.path.join(workdir, name))
  done = read_json(os.path.join(source, DONE_FILE))
  done["copied_from"] = source
  write_json(os.path.join(workdir, DONE_FILE), done)


def resolve_all(spec: str, extra_representations: Sequence[str] = ()):
  """'a:x,b:y' -> [(sweep, run)] of every slice in order, each run once; ValueError on an
  unknown sweep or slice, or an empty part."""
  pairs, seen = [], set()
  for part in spec.split(","):
    if not part.strip():
      raise ValueError("empty slice in --sweep=%r (comma-separated slices: "
                       "inputs:lift:small,aux_tasks:lift:small)" % spec)
    sweep, runs = sweeps.resolve(part.strip(), extra_representations)
    for run in runs:
      if (sweep.name, run.name) not in seen:
        seen.add((sweep.name, run.name))
        pairs.append((sweep, run))
  return pairs


# What each of N > 1 concurrent jobs gets of the GPU: its memory grows as it needs (no
# preallocation) up to a cap of SHARED_FRACTION / N. Preallocated shares of 0.9 / N left too
# little outside XLA's pools for seven jobs with MuJoCo Warp (session 37, H200, no MPS: six of
# seven ran out of memory loading their first program's kernels at 0.129 each); growing
# shares capped at 0.1 each ran all seven.
SHARED_FRACTION = 0.7


def memory_share(parallel: int) -> Dict[str, str]:
  """The XLA memory settings of one of `parallel` concurrent jobs ({} for one job alone)."""
  if parallel <= 1:
    return {}
  return {"XLA_PYTHON_CLIENT_PREALLOCATE": "false",
          "XLA_PYTHON_CLIENT_MEM_FRACTION": "%.3f" % min(0.75, SHARED_FRACTION / parallel)}


def job_environment(parallel: int) -> Optional[Dict[str, str]]:
  """None (inherit) for one job at a time; else ours with `memory_share(parallel)`, unless
  XLA_PYTHON_CLIENT_MEM_FRACTION or XLA_PYTHON_CLIENT_PREALLOCATE is set already."""
  if parallel <= 1:
    return None
  env = dict(os.environ)
  if "XLA_PYTHON_CLIENT_MEM_FRACTION" not in env and "XLA_PYTHON_CLIENT_PREALLOCATE" not in env:
    env.update(memory_share(parallel))
  return env


def run_sweep(spec: str, seeds: int, root: str, budget_env_steps: int = 0, num_envs: int = 0,
              representation_root: str = "runs/representations",
              extra_flags: Sequence[str] = (), dry_run: bool = False,
              stop_on_error: bool = False,
              launcher: Callable[..., subprocess.CompletedProcess] = launch,
              out=print, parallel: int = 1, population: bool = False,
              extra_representations: Sequence[str] = (),
              carried_root: str = "", first_seed: int = 0, stop_after_s: float = 0.0,
              min_job_s: float = 0.0) -> Dict[str, Any]:
  """Runs every (run, seed) of `spec` (one slice, or several comma-separated as one queue);
  returns {'done', 'skipped', 'failed', 'incomplete'} (lists of 'run/seed_k', or
  'sweep/run/seed_k' when `spec` spans several sweeps), and 'stopped_by' (the signal's name)
  when Ctrl-C or SIGTERM stopped the sweep: no job starts after it, and the running ones save
  and stop.

  parallel: jobs at once (threads, each waiting on its own train_agent subprocess); they share
  the machine's accelerator (on a GPU, CUDA MPS lets their kernels overlap).
  population: one job per run trains all its seeds as one program
  (train_agent --num_seeds), each seed still in its own workdir; carried warm starts start
  every member from its own (train_agent --warm_start=<one per seed>).
  first_seed: the seeds are first_seed .. first_seed + seeds - 1 (say 1 and 2 as a population
  beside a seed 0 that ran alone).
  stop_after_s: the sweep's own deadline, from its start: each job gets what is left of it as
  train_agent --stop_after_s (checkpoint and stop), so one that takes a slot freed late stops
  with the others; none starts with less than `min_job_s` left (its compile alone takes
  minutes on a GPU: it would save nothing), it stays incomplete.
  extra_representations: registered representations (repmatters.representations.register)
  added to the inputs and auxiliary-task studies.
  carried_root: an earlier visit's runs (<carried_root>/<sweep>/<run>/seed_<k>): a job without
  a checkpoint under `root` starts from its warm start there, and one DONE there is skipped.
  """
  if parallel < 1:
    raise ValueError("parallel must be >= 1, got %d" % parallel)
  if seeds < 1:
    raise ValueError("seeds must be >= 1, got %d" % seeds)
  if first_seed < 0:
    raise ValueError("first_seed must be >= 0, got %d" % first_seed)
  if stop_after_s < 0 or min_job_s < 0:
    raise ValueError("stop_after_s and min_job_s must be >= 0, got %g and %g" %
                     (stop_after_s, min_job_s))
  sweep_start = time.time()
  pairs = resolve_all(spec, extra_representations)
  several = len({sweep.name for sweep, _ in pairs}) > 1

  def budget_of(sweep) -> sweeps.Budget:
    return sweeps.Budget(env_steps=budget_env_steps or sweep.budget.env_steps,
                         num_envs=num_envs or sweep.budget.num_envs)

  def key_of(sweep, run, job_seeds) -> str:
    return job_key(run, job_seeds, sweep.name if several else "")

  seed_range = range(first_seed, first_seed + seeds)
  if population:
    jobs = [(sweep, run, tuple(seed_range)) for sweep, run in pairs]
  else:
    jobs = [(sweep, run, (seed,)) for sweep, run in pairs for seed in seed_range]
  registry = sweeps.registry(extra_representations)
  budgets = sorted({(b.env_steps, b.num_envs) for b in (budget_of(sw) for sw, _ in pairs)})
  result = {"done": [], "skipped": [], "failed": [], "incomplete": []}
  lock = threading.Lock()
  stop = threading.Event()
  signalled = threading.Event()  # the sweep passed a SIGTERM on to its running jobs
  env = job_environment(parallel)
  out("sweep %s: %d runs x %d seeds%s = %d jobs%s, %s each%s" %
      (spec, len(pairs), seeds, " (%d-%d)" % (seed_range[0], seed_range[-1]) if first_seed else "",
       len(jobs), " (a population of the seeds per run)" if population else "",
       " or ".join("%d env steps x %d envs" % b for b in budgets),
       ", %d at once" % parallel if parallel > 1 else ""))

  def record_failure(failed_path: str, key: str, error: Dict) -> None:
    with lock:
      os.makedirs(os.path.dirname(failed_path), exist_ok=True)
      failed = read_json(failed_path, {})
      failed[key] = error
      write_json(failed_path, failed)

  def clear_failure(failed_path: str, key: str) -> None:
    with lock:
      failed = read_json(failed_path, {})
      if failed.pop(key, None) is not None:
        write_json(failed_path, failed)

  def job_argv(sweep, run, seeds: Sequence[int]) -> Tuple[List[str], List[str]]:
    """(train_agent argv, workdirs) of one job."""
    sweep_dir = os.path.join(root, sweep.name)
    workdirs = [os.path.join(sweep_dir, run.name, "seed_%d" % seed) for seed in seeds]
    if population:
      argv = run.train_flags(seeds[0], budget_of(sweep),
                             os.path.join(sweep_dir, run.name, "seed_{seed}"),
                             representation_root) + ["--num_seeds=%d" % len(seeds)]
    else:
      argv = run.train_flags(seeds[0], budget_of(sweep), workdirs[0], representation_root)
    return argv + ["--progress=false"] + list(extra_flags), workdirs

  experiments: Dict[Tuple[str, str, Tuple[int, ...]], Tuple[str, ...]] = {}

  def experiment_key(sweep, run, seeds: Sequence[int]) -> Tuple[str, ...]:
    """experiment_of the job's argv, worked out once per (sweep, run, seeds)."""
    key = (sweep.name, run.name, tuple(seeds))
    if key not in experiments:
      experiments[key] = experiment_of(job_argv(sweep, run, seeds)[0])
    return experiments[key]

  def same_experiment(sweep, run, seed: int) -> List[str]:
    """Workdirs (under root, then carried_root) of the same experiment as (run, seed) in the
    other sweeps."""
    mine = experiment_key(sweep, run, (seed,))
    found = []
    for other in registry.values():
      for other_run in other.runs if other.name != sweep.name else ():
        if experiment_key(other, other_run, (seed,)) == mine:
          found += [os.path.join(base, other.name, other_run.name, "seed_%d" % seed)
                    for base in (root, carried_root) if base]
    return found

  def one_job(k: int, sweep, run, seeds: Sequence[int], twin: str = "") -> Optional[str]:
    """Runs or skips one job (a seed, or with `population` all seeds of a run in one
    train_agent); returns its result category (None: dry run or cancelled). A `twin` (the
    name of an earlier job of the queue that trains the same experiment) never launches: it
    takes that job's results once they are done."""
    budget = budget_of(sweep)
    sweep_dir = os.path.join(root, sweep.name)
    failed_path = os.path.join(sweep_dir, FAILED_FILE)
    key = job_key(run, seeds)  # (failed.json is the sweep's own)
    argv, workdirs = job_argv(sweep, run, seeds)
    carried = [os.path.join(carried_root, sweep.name, run.name, "seed_%d" % seed)
               for seed in seeds] if carried_root else []
    head = "[%d/%d] %s" % (k, len(jobs), key_of(sweep, run, seeds))
    if stop.is_set():
      return None
    changed = [(w, spec_change(argv, w, seed)) for w, seed in zip(workdirs, seeds)]
    changed = [(w, c) for w, c in changed if c]
    done = [is_done(w, budget) for w in workdirs]
    checkpointed = [has_checkpoint(w) for w in workdirs]
    if carried and not any(checkpointed):
      done = [d or is_done(c, budget) for d, c in zip(done, carried)]
    if all(done):
      out("%s: done, skipped%s" % (head, "".join(
          "\n    note: %s trained with another spec than this launch asks (%s); use a new "
          "--root to train that one" % (w, c) for w, c in changed)))
      return "skipped"
    if not any(done) and not any(checkpointed):
      # The same experiment finished in another sweep: its results stand for this one's.
      sources = [next((w for w in same_experiment(sweep, run, seed) if is_done(w, budget)), "")
                 for seed in seeds]
      if all(sources):
        if dry_run:
          out("%s: the same experiment as %s, done: copied from it" % (head, ", ".join(sources)))
          return None
        for source, w in zip(sources, workdirs):
          copy_finished(source, w)
        out("%s: done as %s (the same experiment), copied" % (head, ", ".join(sources)))
        return "skipped"
    if twin:
      out("%s: the same experiment as %s: %s" % (
          head, twin, "copied from it once it is done" if dry_run else
          "not done yet, so nothing to copy (resumes next time)"))
      return None if dry_run else "incomplete"
    problems = sweeps.check_run(run, representation_root, check_files=not dry_run)
    for w, c in changed:
      problems.append("%s has a checkpoint of another spec than this launch asks (%s), which a "
                      "resume would ignore: use a new --root (or remove the workdir) to train "
                      "with these flags, or launch with the ones it was started with to resume "
                      "it" % (w, c))
    if any(done):
      problems.append("seeds %s are done and %s are not: a population job trains its seeds "
                      "together; finish them without --population"
                      % ([s for s, d in zip(seeds, done) if d],
                         [s for s, d in zip(seeds, done) if not d]))
    warm = [os.path.join(c, WARM_START_FILE) for c in carried
            if os.path.isfile(os.path.join(c, WARM_START_FILE))]
    if warm and not any(checkpointed):
      # (each visit links its representations under its own root: the directory may differ)
      for c, seed in zip(carried, seeds):
        change = spec_change(argv, c, seed, ignore=("representation_dir",), any_record=True)
        if change:
          problems.append("the carried run %s was trained with another spec than this launch "
                          "asks (%s): launch it with its own flags, or use another "
                          "--carried_root" % (c, change))
      if len(warm) < len(seeds):
        problems.append("only %s of seeds %s have a warm start under --carried_root: a "
                        "population starts all its members from theirs or none" %
                        (", ".join(warm), list(seeds)))
      else:
        argv.append("--warm_start=" + ",".join(warm))
    if dry_run:
      out("%s: %s %s%s" % (head, TRAIN_AGENT, " ".join(argv),
                           "".join("\n    cannot run: " + p for p in problems)))
      return None
    start = time.time()
    if stop_after_s and not problems:
      left = stop_after_s - (start - sweep_start)
      if left < max(min_job_s, 1.0):
        out("%s: not started, %.0f s left of the sweep's %.0f s (at least %.0f s needed; "
            "resumes next time)" % (head, max(left, 0.0), stop_after_s, min_job_s))
        return "incomplete"
      argv.append("--stop_after_s=%.0f" % left)
    if problems:
      error = {"reason": "cannot run: " + "; ".join(problems)}
    else:
      resuming = all(checkpointed)
      out("%s: %s" % (head, "resuming" if resuming else
                      "starting from %s" % ", ".join(warm) if warm else "starting"))
      for w in workdirs:
        os.makedirs(w, exist_ok=True)
      log_path = os.path.join(workdirs[0] if len(workdirs) == 1 else
                              os.path.join(sweep_dir, run.name), LOG_FILE)
      proc = launcher(argv, log_path, env)
      # A job that had saved and was exiting when the sweep's SIGTERM reached it dies of the
      # signal itself (-15, session 37); its checkpoint stands, so it resumes like the others.
      interrupted = proc.returncode in INTERRUPTED_CODES or (
          signalled.is_set() and proc.returncode == -signal.SIGTERM)
      summary = last_summary(proc.stdout) if proc.returncode == 0 or interrupted else None
      members = None
      if summary is not None:
        members = ([summary] if not population else
                   [summary.get("members", {}).get(w) for w in workdirs])
      if (proc.returncode == 0 and members and all(members) and
          all(m.get("env_steps", 0) >= budget.env_steps for m in members)):
        for w, m in zip(workdirs, members):
          write_json(os.path.join(w, DONE_FILE),
                     {"flags": argv, "budget": budget.__dict__, "summary": m,
                      "wall_clock_s_this_call": time.time() - start})
        clear_failure(failed_path, key)
        out("%s: done in %.0f s (%s)" % (head, time.time() - start,
                                         "; ".join(_brief(m) for m in members)))
        return "done"
      if proc.returncode == 0 or interrupted:
        out("%s: %s at %s env steps (resumes next time)" %
            (head, "interrupted, checkpoint saved," if interrupted else "stopped early",
             summary.get("env_steps") if summary else "?"))
        return "incomplete"
      error = {"reason": "train_agent exit code %d" % proc.returncode,
               "stderr_tail": proc.stderr[-2000:]}
      message = last_error(proc.stderr)
      if message:
        error["reason"] += ": " + message
    error.update({"workdirs": workdirs, "flags": argv,
                  "time": time.strftime("%Y-%m-%d %H:%M:%S")})
    record_failure(failed_path, key, error)
    out("%s: FAILED (%s), see %s" % (head, error["reason"].splitlines()[0][:1000], failed_path))
    if stop_on_error:
      stop.set()
    return "failed"

  def on_signal(name: str) -> None:  # no job starts after it; the running ones save and stop
    stop.set()
    if name == "SIGTERM":
      signalled.set()
    pass_on(name)   # (only `launch` registers children: nothing to do for other launchers)

  # A job that repeats an earlier one's experiment (another sweep's run with the same flags)
  # waits for it instead of training it twice: it takes that job's results after the queue.
  twin_of, first_of = {}, {}
  for k, (sweep, run, job_seeds) in enumerate(jobs, 1):
    what = experiment_key(sweep, run, job_seeds)
    if what in first_of:
      twin_of[k] = first_of[what]
    else:
      first_of[what] = key_of(sweep, run, job_seeds)
  with stop_signals.StopRequest("sweep %s" % spec, on_request=on_signal) as interrupt:
    outcomes = {}
    queue = [(k, job) for k, job in enumerate(jobs, 1) if k not in twin_of]
    if parallel == 1:
      for k, (sweep, run, job_seeds) in queue:
        outcomes[k] = one_job(k, sweep, run, job_seeds)
        if stop.is_set():
          break
    else:
      with concurrent.futures.ThreadPoolExecutor(max_workers=parallel) as pool:
        futures = {k: pool.submit(one_job, k, sweep, run, job_seeds)
                   for k, (sweep, run, job_seeds) in queue}
        outcomes = {k: f.result() for k, f in futures.items()}
    for k in sorted(twin_of):
      sweep, run, job_seeds = jobs[k - 1]
      outcomes[k] = one_job(k, sweep, run, job_seeds, twin=twin_of[k])
    outcomes = [outcomes.get(k) for k in range(1, len(jobs) + 1)]
  for (sweep, run, job_seeds), outcome in zip(jobs, outcomes):
    if outcome is not None:
      result[outcome] += [key_of(sweep, run, (seed,)) for seed in job_seeds]
  out("sweep %s: %d done, %d skipped, %d incomplete, %d failed%s" %
      (spec, len(result["done"]), len(result["skipped"]), len(result["incomplete"]),
       len(result["failed"]), "; stopped by %s (run it again to go on)" % interrupt.requested
       if interrupt.requested else ""))
  if interrupt.requested:
    result["stopped_by"] = interrupt.requested
  return result


def missing_ranges(spec: str, representation_root: str,
                   extra_representations: Sequence[str] = ()) -> List[Tuple[str, str, str]]:
  """(model, size, directory) of every embedding range (range_<size>.json) that the generated
  tasks of the runs of `spec` need and that is not there yet, each once; trained models
  without a checkpoint directory are left out (check_run reports them)."""
  from repmatters.representations import ranges  # pylint: disable=g-import-not-at-top
  out = []
  for _, run in resolve_all(spec, extra_representations):
    if not run.aux_from_representation:
      continue
    directory = run.representation_dir(representation_root)
    if sweeps.is_trained(run.representation) and not os.path.isdir(directory):
      continue
    size = run.range_size()
    need = (run.representation, size, directory)
    if need not in out and not os.path.exists(os.path.join(directory, ranges.RANGE_FILE % size)):
      out.append(need)
  return out


def _brief(summary: Dict) -> str:
  keys = ("env_steps", "success", "success_any")
  return ", ".join("%s=%s" % (k, summary[k]) for k in keys if k in summary)


def list_sweeps(out=print, extra_representations: Sequence[str] = ()) -> None:
  for name, sweep in sorted(sweeps.registry(extra_representations).items()):
    out("%s: %s (%d runs; default budget %d env steps x %d envs)" %
        (name, sweep.description, len(sweep.runs), sweep.budget.env_steps, sweep.budget.num_envs))
    for value, names in sorted(sweep.slices().items()):
      out("  %s:%s  (%d runs)" % (name, value, len(names)))
    for run in sweep.runs:
      out("    %s  %s" % (run.name, " ".join(run.flags)))


def main(argv):
  del argv
  extra = FLAGS.extra_representations
  if FLAGS.list:
    list_sweeps(extra_representations=extra)
    return 0
  if not FLAGS.sweep:
    raise app.UsageError("--sweep is required (or --list)")
  if FLAGS.seeds < 1:
    raise app.UsageError("--seeds must be >= 1 (seeds 0 .. N-1 per run), got %d" % FLAGS.seeds)
  if FLAGS.first_seed < 0:
    raise app.UsageError("--first_seed must be >= 0, got %d" % FLAGS.first_seed)
  if FLAGS.stop_after_s < 0 or FLAGS.min_job_s < 0:
    raise app.UsageError("--stop_after_s and --min_job_s must be >= 0, got %g and %g" %
                         (FLAGS.stop_after_s, FLAGS.min_job_s))
  try:
    resolve_all(FLAGS.sweep, extra)
  except ValueError as e:
    raise app.UsageError(str(e)) from e
  if FLAGS.missing_ranges:
    for need in missing_ranges(FLAGS.sweep, FLAGS.representation_root, extra):
      print(" ".join(need))
    return 0
  result = run_sweep(FLAGS.sweep, FLAGS.seeds, FLAGS.root, FLAGS.budget_env_steps,
                     FLAGS.budget_num_envs, FLAGS.representation_root, FLAGS.extra_flag,
                     FLAGS.dry_run, FLAGS.stop_on_error, parallel=FLAGS.parallel,
                     population=FLAGS.population, extra_representations=extra,
                     carried_root=FLAGS.carried_root, first_seed=FLAGS.first_seed,
                     stop_after_s=FLAGS.stop_after_s, min_job_s=FLAGS.min_job_s)
  if result.get("stopped_by"):
    return stop_signals.exit_code(result["stopped_by"])
  return 1 if result["failed"] else 0


def define_flags() -> None:
  """The binary's flags (defined only when run, so tests can import this module)."""
  flags.DEFINE_string("sweep", None, "sweep name, optionally with slices: inputs:lift:small; "
                      "several, comma-separated, as one queue: "
                      "inputs:lift:small,aux_tasks:lift:small")
  flags.DEFINE_integer("seeds", 3, "seeds per run: 0 .. N-1, or from --first_seed")
  flags.DEFINE_integer("first_seed", 0, "the first seed: seeds first_seed .. first_seed+N-1 "
                       "(e.g. --first_seed=1 --seeds=2 --population beside a seed 0 run alone)")
  flags.DEFINE_string("root", "runs/sweeps", "root of the sweeps' workdirs")
  flags.DEFINE_string("representation_root", "runs/representations",
                      "checkpoints of trained representations: <root>/<name>[_<size>]")
  flags.DEFINE_integer("budget_env_steps", 0, "env steps per run (0: the sweep's default)")
  flags.DEFINE_integer("budget_num_envs", 0, "parallel envs per run (0: the sweep's default)")
  flags.DEFINE_multi_string("extra_flag", [], "extra train_agent flag for every run, e.g. "
                            "--extra_flag=--stop_after_s=3000")
  flags.DEFINE_list("extra_representations", [], "representations of your own "
                    "(repmatters.representations.register; binaries find them through "
                    "$REPMATTERS_REPRESENTATIONS) added to the inputs and aux_tasks studies")
  flags.DEFINE_bool("dry_run", False, "print the commands, run nothing")
  flags.DEFINE_bool("list", False, "list sweeps, slices and runs")
  flags.DEFINE_bool("missing_ranges", False, "print 'model size dir' for every embedding range "
                    "the slice's generated tasks need and lack (experiments/embedding_range.py "
                    "computes them), run nothing")
  flags.DEFINE_bool("stop_on_error", False, "stop at the first failed run")
  flags.DEFINE_bool("population", False, "train the seeds of each run together as one "
                    "program (train_agent --num_seeds), one job per run")
  flags.DEFINE_string("carried_root", "", "an earlier visit's runs (<dir>/<sweep>/<run>/seed_<k>, "
                      "experiments/collect_sweep.py): start from their warm_start.npz, skip "
                      "those DONE")
  flags.DEFINE_float("stop_after_s", 0.0, "the sweep's deadline in seconds from its start (0: "
                     "none): each job checkpoints and stops by it (train_agent --stop_after_s "
                     "of what is left), and no job starts in its last --min_job_s")
  flags.DEFINE_float("min_job_s", 0.0, "with --stop_after_s: start no job with less left")
  flags.DEFINE_integer("parallel", 1, "jobs at once on this machine (they share its GPU; each "
                       "grows to at most 0.7/N of its memory unless "
                       "XLA_PYTHON_CLIENT_MEM_FRACTION is set)")


if __name__ == "__main__":
  define_flags()
  app.run(main)
