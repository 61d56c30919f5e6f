"""experiments/device_suite.sh: caches and checkpoints travel between visits; REP_MODELS items."""

import json
import os
import subprocess
import sys
import tarfile
import time

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
SUITE = os.path.join(ROOT, "experiments", "device_suite.sh")


def _suite(tmp_path, runs, out, stages, limit_s=None, **env):
  """Runs the suite; limit_s: under `timeout limit_s`, as the device calls run it."""
  full = dict(os.environ, RUNS=str(runs), OUT=str(out), STAGES=stages,
              DEVICE_KERNELS=str(tmp_path / "no_kernels_built_ahead"))
  full.update(env)
  full.pop("JAX_COMPILATION_CACHE_DIR", None)
  full.pop("WARP_CACHE_PATH", None)
  limit = ["timeout", str(limit_s)] if limit_s else []
  return subprocess.run(limit + ["bash", SUITE], cwd=tmp_path, env=full, capture_output=True,
                        text=True, timeout=120)


def test_caches_and_checkpoints_round_trip(tmp_path):
  runs = tmp_path / "visit1"
  for path, text in [("cache/jax/jit_train-abc123", "executable"),
                     ("cache/warp/wp_smooth_1a2b/smooth.sm90.cubin", "cubin"),
                     ("cache/warp/wp_smooth_1a2b/smooth.cu", "source"),
                     ("agent_lift/checkpoints/4096/state", "weights"),
                     ("agent_lift/checkpoints/2048/state", "older"),
                     ("agent_lift/chunks.csv", "env_steps\n4096\n")]:
    (runs / path).parent.mkdir(parents=True, exist_ok=True)
    (runs / path).write_text(text)
  out = tmp_path / "out1"
  proc = _suite(tmp_path, runs, out, "pack")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  with tarfile.open(out / "cache.tar.gz") as tar:
    names = set(tar.getnames())
  assert "cache/jax/jit_train-abc123" in names
  assert "cache/warp/wp_smooth_1a2b/smooth.sm90.cubin" in names
  assert "cache/warp/wp_smooth_1a2b/smooth.cu" not in names  # Warp's sources stay behind
  parts = sorted(p.name for p in out.iterdir() if p.name.startswith("ckpts.tar.gz.part"))
  assert parts

  # The next visit carries the returned files as runs/carry and unpacks them.
  carry = tmp_path / "runs" / "carry"
  carry.mkdir(parents=True)
  for name in parts + ["cache.tar.gz"]:
    (carry / name).write_bytes((out / name).read_bytes())
  runs2 = tmp_path / "visit2"
  proc = _suite(tmp_path, runs2, tmp_path / "out2", "unpack")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "compile caches restored" in proc.stdout
  assert (runs2 / "cache/jax/jit_train-abc123").read_text() == "executable"
  assert (runs2 / "cache/warp/wp_smooth_1a2b/smooth.sm90.cubin").read_text() == "cubin"
  assert (runs2 / "agent_lift/checkpoints/4096/state").read_text() == "weights"
  assert not (runs2 / "agent_lift/checkpoints/2048").exists()  # only the newest travels


def test_kernels_built_ahead_of_time_join_the_warp_cache_without_overwriting(tmp_path):
  kernels = tmp_path / "warp-kernels"   # as the prelude leaves .device/warp_kernels.tar.gz
  for name, text in [("1.18.0/wp_smooth_9b1e724/wp_smooth_9b1e724.sm90.cubin", "ahead"),
                     ("1.18.0/wp_smooth_9b1e724/wp_smooth_9b1e724.meta", "ahead"),
                     ("1.18.0/wp_ccd_7f4e6da/wp_ccd_7f4e6da.sm90.cubin", "ahead"), (".unpacked", "")]:
    (kernels / name).parent.mkdir(parents=True, exist_ok=True)
    (kernels / name).write_text(text)
  runs = tmp_path / "visit"
  built = runs / "cache/warp/1.18.0/wp_ccd_7f4e6da/wp_ccd_7f4e6da.sm90.cubin"
  built.parent.mkdir(parents=True)
  built.write_text("built on the GPU")
  proc = _suite(tmp_path, runs, tmp_path / "out", "pack", DEVICE_KERNELS=str(kernels),
                PACK_CHECKPOINTS="0")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "warp kernels built ahead of time: 2 modules" in proc.stdout
  cache = runs / "cache/warp/1.18.0"
  assert (cache / "wp_smooth_9b1e724/wp_smooth_9b1e724.sm90.cubin").read_text() == "ahead"
  assert built.read_text() == "built on the GPU"   # a file already there stays
  assert not (runs / "cache/warp/.unpacked").exists()
  proc = _suite(tmp_path, tmp_path / "other", tmp_path / "out2", "pack", PACK_CHECKPOINTS="0")
  # none kept and an empty Warp cache: the jobs will compile Warp's modules, and it says so
  assert "warp kernels built ahead of time:" not in proc.stdout
  assert "no warp kernels built ahead of time and none cached" in proc.stdout


def test_a_big_compile_cache_travels_in_parts(tmp_path):
  """A cache over PACK_PART_BYTES returns split (session 41: 22.4 MB packed, over the 16 MiB a
  returned file may have) and unpacks from the parts; a later small pack leaves no stale part."""
  runs = tmp_path / "visit1"
  blob = os.urandom(40_000)  # incompressible, so the packed cache is bigger than one part
  (runs / "cache/warp/wp_ccd_9f9f").mkdir(parents=True)
  (runs / "cache/warp/wp_ccd_9f9f/ccd.sm90.cubin").write_bytes(blob)
  (runs / "cache/jax").mkdir(parents=True)
  (runs / "cache/jax/jit_chunk-77").write_text("executable")
  out = tmp_path / "out1"
  proc = _suite(tmp_path, runs, out, "pack", PACK_PART_BYTES="16000", PACK_CHECKPOINTS="0")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  parts = sorted(p.name for p in out.iterdir() if p.name.startswith("cache.tar.gz.part"))
  assert len(parts) >= 3 and not (out / "cache.tar.gz").exists()
  assert all((out / p).stat().st_size <= 16000 for p in parts)
  assert "returned as cache.tar.gz.part" in proc.stdout

  carry = tmp_path / "runs" / "carry"
  carry.mkdir(parents=True)
  for name in parts:
    (carry / name).write_bytes((out / name).read_bytes())
  runs2 = tmp_path / "visit2"
  proc = _suite(tmp_path, runs2, tmp_path / "out2", "unpack")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert (runs2 / "cache/warp/wp_ccd_9f9f/ccd.sm90.cubin").read_bytes() == blob
  assert (runs2 / "cache/jax/jit_chunk-77").read_text() == "executable"

  # The same $OUT, packed again once the cache is small: one file, no stale part.
  (runs / "cache/warp/wp_ccd_9f9f/ccd.sm90.cubin").write_text("small")
  proc = _suite(tmp_path, runs, out, "pack", PACK_PART_BYTES="16000", PACK_CHECKPOINTS="0")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert (out / "cache.tar.gz").exists()
  assert not [p for p in out.iterdir() if p.name.startswith("cache.tar.gz.part")]


def test_a_cache_carried_over_several_calls_joins_its_parts(tmp_path):
  """Parts too big to carry in one call travel in one directory each (runs/c0, runs/c1, ...):
  unpack joins them across the directories in the order of their names; a part missing is
  said, and the stage fails."""
  runs = tmp_path / "visit1"
  blob = os.urandom(40_000)
  (runs / "cache/jax").mkdir(parents=True)
  (runs / "cache/jax/jit_chunk-77").write_bytes(blob)
  out = tmp_path / "out1"
  proc = _suite(tmp_path, runs, out, "pack", PACK_PART_BYTES="16000", PACK_CHECKPOINTS="0")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  parts = sorted(p.name for p in out.iterdir() if p.name.startswith("cache.tar.gz.part"))
  assert len(parts) == 3, parts
  dirs = []
  for k, name in enumerate(reversed(parts)):  # the directories' order is not the parts'
    carry = tmp_path / "runs" / ("c%d" % k)
    carry.mkdir(parents=True)
    (carry / name).write_bytes((out / name).read_bytes())
    dirs.append("runs/c%d" % k)
  runs2 = tmp_path / "visit2"
  proc = _suite(tmp_path, runs2, tmp_path / "out2", "unpack", CKPT_PARTS_DIR=" ".join(dirs))
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "compile caches restored from 3 part(s)" in proc.stdout
  assert (runs2 / "cache/jax/jit_chunk-77").read_bytes() == blob
  os.remove(tmp_path / "runs" / "c1" / parts[1])
  proc = _suite(tmp_path, tmp_path / "visit3", tmp_path / "out3", "unpack",
                CKPT_PARTS_DIR=" ".join(dirs))
  assert "the compile cache's 2 part(s) do not unpack (one missing?)" in proc.stderr, proc.stderr
  assert not (tmp_path / "visit3" / "cache" / "jax" / "jit_chunk-77").exists()  # no half file


def test_a_cache_with_no_room_in_the_return_stays_behind(tmp_path):
  """The device tool returns at most 8 files and 64 MiB from $OUT and leaves out what is over:
  a compile cache that would not fit beside the runs' tarball is not packed (said so), and an
  earlier pack's cache parts go."""
  runs = tmp_path / "visit1"
  (runs / "cache/jax").mkdir(parents=True)
  (runs / "cache/jax/jit_chunk-77").write_bytes(os.urandom(40_000))
  (runs / "agent/chunks.csv").parent.mkdir(parents=True)
  (runs / "agent/chunks.csv").write_text("env_steps\n1\n")
  out = tmp_path / "out"
  out.mkdir()
  (out / "cache.tar.gz.partaa").write_text("stale")
  for k in range(5):
    (out / ("measured_%d.txt" % k)).write_text("x")
  # With runs.tar.gz and versions.txt, 7 files: the cache's 3 parts would make 10.
  proc = _suite(tmp_path, runs, out, "pack", PACK_PART_BYTES="16000", PACK_CHECKPOINTS="0")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "in 3 part(s): left behind, no room beside the 7 files" in proc.stdout, proc.stdout
  assert sorted(p.name for p in out.iterdir()) == ["measured_%d.txt" % k for k in range(5)] + [
      "runs.tar.gz", "versions.txt"]
  # By bytes too: one part would fit the file count, not OUT_MAX_BYTES.
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", OUT_MAX_BYTES="30000",
                OUT_RESERVE_BYTES="0")
  assert "left behind, no room" in proc.stdout and not (out / "cache.tar.gz").exists()
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0")
  assert "returned as cache.tar.gz" in proc.stdout and (out / "cache.tar.gz").exists()
  # XLA's programs alone (Warp's kernels travel built ahead of time).
  (runs / "cache/warp").mkdir()
  (runs / "cache/warp/kernel.cubin").write_text("cubin")
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PACK_CACHE_DIRS="cache/jax")
  with tarfile.open(out / "cache.tar.gz") as tar:
    assert [n for n in tar.getnames() if n.startswith("cache/warp")] == []
    assert "cache/jax/jit_chunk-77" in tar.getnames()


def test_unpack_without_anything_to_restore_fails(tmp_path):
  (tmp_path / "runs" / "carry").mkdir(parents=True)
  proc = _suite(tmp_path, tmp_path / "visit", tmp_path / "out", "unpack")
  assert ("no runs/carry/ckpts.tar.gz.part* or runs/carry/cache.tar.gz(.part*) to restore"
          in proc.stderr)


def test_rep_model_items_carry_their_own_flags_and_workdirs(tmp_path):
  """REP_MODELS="model:flag=value" trains, evaluates and ranges in rep_<model>_<flagvalue>.

  The stage's ranges run at the models' GPU share ($MEM_FRACTION) with 100 batches by default,
  and their output goes into the model's eval log.
  """
  bindir = tmp_path / "bin"
  bindir.mkdir()
  log = tmp_path / "calls.log"
  fake = bindir / "python3"
  fake.write_text("#!/bin/bash\necho \"mem=$XLA_PYTHON_CLIENT_MEM_FRACTION $*\" >> %s\n"
                  "echo \"ran $1\"\n" % log)
  fake.chmod(0o755)
  runs = tmp_path / "runs_dev"
  proc = _suite(tmp_path, runs, tmp_path / "out", "reps",
                REP_MODELS="transporter beta_vae_disentangled:beta=4 beta_vae_entangled:size=small",
                REP_S="1", MEM_FRACTION="0.13",
                PATH="%s:%s" % (bindir, os.environ["PATH"]))
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = log.read_text().splitlines()
  train = [c for c in calls if "train_representation.py" in c]
  assert len(train) == 3
  small = [c for c in calls if "embedding_range.py" in c and "_sizesmall" in c]
  assert len(small) == 1 and "--size=small" in small[0]   # a per-size model: its own size only
  beta = [c for c in train if "--model=beta_vae_disentangled" in c][0]
  assert "--beta=4" in beta and "--workdir=%s/rep_beta_vae_disentangled_beta4" % runs in beta
  tp = [c for c in train if "--model=transporter" in c][0]
  assert "--beta" not in tp and "--workdir=%s/rep_transporter " % runs in tp + " "
  evals = [c for c in calls if "evaluate_representation.py" in c]
  assert any("rep_beta_vae_disentangled_beta4" in c for c in evals)
  ranges = [c for c in calls if "embedding_range.py" in c and "_beta4" in c]
  assert ranges and all("--model=beta_vae_disentangled " in c + " " for c in ranges)
  all_ranges = [c for c in calls if "embedding_range.py" in c]
  assert len(all_ranges) == 5   # small + medium of two shared models, one per-size model
  assert all(c.startswith("mem=0.13 ") and "--num_batches=100" in c for c in all_ranges)
  eval_log = (runs / "rep_transporter_eval.log").read_text().splitlines()
  assert eval_log.count("ran experiments/embedding_range.py") == 2
  assert "ran experiments/evaluate_representation.py" in eval_log


def test_study_links_the_chosen_workdirs(tmp_path):
  """The study stage links each model's workdir (LINK_<model> overrides) for run_sweep.py."""
  bindir = tmp_path / "bin"
  bindir.mkdir()
  # A fake python3 logs its arguments; run_sweep.py --missing_ranges really runs (from the repo).
  (bindir / "python3").write_text(
      "#!/bin/bash\nif [[ \"$*\" == *--missing_ranges* ]]; then cd %s && exec %s \"$@\"; fi\n"
      "echo \"$*\" >> %s\n" % (ROOT, sys.executable, tmp_path / "calls.log"))
  (bindir / "python3").chmod(0o755)
  runs = tmp_path / "runs_dev"
  for w in ("rep_monet", "rep_beta_vae_disentangled", "rep_beta_vae_disentangled_beta4",
            "rep_beta_vae_entangled_sizesmall"):
    (runs / w).mkdir(parents=True)
  # The Small slices of the inputs and aux-task studies as one queue; MONet's Small range is
  # there already.
  (runs / "rep_monet" / "range_small.json").write_text("{}")
  proc = _suite(tmp_path, runs, tmp_path / "out", "study",
                STUDY="inputs:lift:small,aux_tasks:lift:small",
                LINK_beta_vae_disentangled="rep_beta_vae_disentangled_beta4",
                STUDY_FLAGS="--override=updates_per_iteration=32 --eval_every_chunks=5",
                STUDY_ENVS="1024", PATH="%s:%s" % (bindir, os.environ["PATH"]))
  assert proc.returncode == 0, proc.stdout + proc.stderr
  links = runs / "representations"
  assert os.readlink(links / "beta_vae_disentangled") == "../rep_beta_vae_disentangled_beta4"
  assert os.readlink(links / "monet") == "../rep_monet"
  assert not (links / "transporter").exists()
  assert os.readlink(links / "beta_vae_entangled_small") == "../rep_beta_vae_entangled_sizesmall"
  sweep_call = [c for c in (tmp_path / "calls.log").read_text().splitlines()
                if "run_sweep.py" in c and "--missing_ranges" not in c]
  assert len(sweep_call) == 1
  assert ("--extra_flag=--override=updates_per_iteration=32 --extra_flag=--eval_every_chunks=5"
          in sweep_call[0])
  assert "--budget_num_envs=1024" in sweep_call[0].split()
  assert "--sweep=inputs:lift:small,aux_tasks:lift:small" in sweep_call[0].split()
  plots = [c for c in (tmp_path / "calls.log").read_text().splitlines() if "plot.py" in c]
  assert [[a for a in c.split() if a.startswith("--sweep=") or a.startswith("--out=")]
          for c in plots] == [["--sweep=%s" % s, "--out=%s/suite_figures/%s" % (runs, f)]
                              for s, f in (("inputs:lift:small", "inputs_lift_small"),
                                           ("aux_tasks:lift:small", "aux_tasks_lift_small"))]
  # The embedding ranges the slice's generated tasks need and lack (run_sweep.py
  # --missing_ranges), each computed once: not MONet's (there) nor the Transporter's (no
  # checkpoint), the untrained models' too.
  calls = (tmp_path / "calls.log").read_text().splitlines()
  ranges = sorted(c.split("--representation_dir=")[1].split()[0] + ":" + c.split("--size=")[1].split()[0]
                  for c in calls if "embedding_range.py" in c)
  assert ranges == ["%s/representations/%s:small" % (runs, d) for d in (
      "beta_vae_entangled_small", "colour_segmentation", "random_projection_small")]


def test_unpack_restores_several_carried_dirs(tmp_path):
  """CKPT_PARTS_DIR="a b": the checkpoints of both earlier visits are restored."""
  import io  # pylint: disable=import-outside-toplevel
  for carry, member in (("runs/carry_a", "rep_monet/checkpoints/7/state"),
                        ("runs/carry_b", "agent_lift/checkpoints/9/state")):
    (tmp_path / carry).mkdir(parents=True)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w:gz") as tar:
      info = tarfile.TarInfo(member)
      info.size = 5
      tar.addfile(info, io.BytesIO(b"bytes"))
    (tmp_path / carry / "ckpts.tar.gz.partaa").write_bytes(buf.getvalue())
  runs = tmp_path / "visit"
  proc = _suite(tmp_path, runs, tmp_path / "out", "unpack",
                CKPT_PARTS_DIR="runs/carry_a runs/carry_b")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert (runs / "rep_monet/checkpoints/7/state").read_text() == "bytes"
  assert (runs / "agent_lift/checkpoints/9/state").read_text() == "bytes"


def test_learnerbench_stage_writes_a_row_per_head_count(tmp_path):
  flags = ("--updates_per_call=1 --calls=1 --override=batch_size=4 "
           "--override=policy_torso_size=8 --override=critic_torso_size=8 "
           "--override=policy_head_size=8 --override=critic_head_size=8")
  env = dict(os.environ, RUNS=str(tmp_path / "runs"), OUT=str(tmp_path / "out"),
             STAGES="learnerbench", POP_TASK="point_mass", LB_TASKS="0,4", LB_SAMPLES="2",
             LB_FLAGS=flags, JAX_PLATFORMS="cpu")
  env.pop("JAX_COMPILATION_CACHE_DIR", None)
  proc = subprocess.run(["bash", SUITE], cwd=ROOT, env=env, capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stderr[-2000:]
  with open(tmp_path / "out" / "bench_learner.jsonl") as f:
    rows = [json.loads(line) for line in f]
  assert [r["num_tasks"] for r in rows] == [3, 4] and "ms/update" in proc.stdout


def _stand_in_python(tmp_path, script: str) -> str:
  """A PATH whose python3 is the shell `script` (a stand-in for the suite's python jobs)."""
  bin_dir = tmp_path / "bin"
  bin_dir.mkdir()
  (bin_dir / "python3").write_text("#!/bin/sh\n%s\n" % script)
  (bin_dir / "python3").chmod(0o755)
  return "%s:%s" % (bin_dir, os.environ["PATH"])


def test_timed_packs_return_the_run_while_it_is_still_going(tmp_path):
  # A stand-in python3 that "trains" for 4 s: the packs at 1 s and 2 s happen during it.
  path = _stand_in_python(tmp_path, "sleep 4")
  runs = tmp_path / "visit"
  (runs / "agent_lift/checkpoints/4096").mkdir(parents=True)
  (runs / "agent_lift/checkpoints/4096/state").write_text("weights")
  (runs / "agent_lift/chunks.csv").write_text("env_steps\n4096\n")
  out = tmp_path / "out"
  out.mkdir()
  (out / "ckpts.tar.gz.partzz").write_text("an earlier pack's last part")
  proc = _suite(tmp_path, runs, out, "agents", PACK_AT="1 2", AGENT_EVALS="", TASKS="lift",
                PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  log = (runs / "pack_at.log").read_text()
  assert "== pack at 1 s" in log and "== pack at 2 s" in log, log
  parts = sorted(p.name for p in out.iterdir() if p.name.startswith("ckpts.tar.gz.part"))
  assert parts == ["ckpts.tar.gz.partaa"]  # the stale part went
  with tarfile.open(out / "runs.tar.gz") as tar:
    assert "./agent_lift/chunks.csv" in tar.getnames()


def test_a_pack_timer_not_yet_due_is_stopped_quietly(tmp_path):
  # The run ends long before its pack time: the timer is stopped, not waited for, and bash
  # prints no "Terminated" job line for it (session 25's call 4 log had one).
  path = _stand_in_python(tmp_path, "sleep 1")
  runs = tmp_path / "visit"
  start = time.time()
  proc = _suite(tmp_path, runs, tmp_path / "out", "agents", PACK_AT="120", PACK_EARLY="0",
                AGENT_EVALS="", TASKS="lift", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert time.time() - start < 60
  assert "Terminated" not in proc.stdout + proc.stderr, proc.stdout + proc.stderr
  assert "== pack at" not in (runs / "pack_at.log").read_text()


def test_agents_start_new_workdirs_from_warm_starts(tmp_path):
  # A stand-in python3 that records its arguments: lift has a warm start, push has none.
  path = _stand_in_python(tmp_path, 'echo "$@" >> "%s"' % (tmp_path / "calls"))
  warm = tmp_path / "warm"
  warm.mkdir()
  (warm / "agent_lift.npz").write_bytes(b"stand-in")
  proc = _suite(tmp_path, tmp_path / "visit", tmp_path / "out", "agents", AGENT_EVALS="",
                TASKS="lift push", WARM_START_DIR=str(warm),
                PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = (tmp_path / "calls").read_text().splitlines()
  lift = [c for c in calls if "--task=lift" in c]
  push = [c for c in calls if "--task=push" in c]
  assert len(lift) == 1 and "--warm_start=%s/agent_lift.npz" % warm in lift[0], calls
  assert len(push) == 1 and "--warm_start" not in push[0], calls


def test_per_task_flags_and_evaluations_reach_that_task_alone(tmp_path):
  path = _stand_in_python(tmp_path, 'echo "$@" >> "%s"' % (tmp_path / "calls"))
  proc = _suite(tmp_path, tmp_path / "visit", tmp_path / "out", "agents", TASKS="push stack",
                AGENT_EVALS="eval_final:greedy", AGENT_FLAGS="--seed=3",
                AGENT_FLAGS_push="--override=scheduler_temperature=0.5",
                AGENT_EVALS_push="eval_green_first:--schedule=reach_green,match_positions",
                PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = (tmp_path / "calls").read_text().splitlines()
  train = {t: [c for c in calls if "train_agent.py --task=%s" % t in c] for t in ("push", "stack")}
  assert len(train["push"]) == 1 and len(train["stack"]) == 1, calls
  assert train["push"][0].endswith("--seed=3 --override=scheduler_temperature=0.5"), calls
  assert "--seed=3" in train["stack"][0] and "temperature" not in train["stack"][0], calls
  evals = [c for c in calls if "evaluate.py" in c]
  push = [c for c in evals if "agent_push" in c]
  stack = [c for c in evals if "agent_stack" in c]
  assert len(push) == 2 and len(stack) == 1, evals
  assert any("--schedule=reach_green,match_positions" in c and "eval_green_first.json" in c
             for c in push), evals
  assert "--schedule" not in stack[0], evals
  # The summary names each task's evaluations (here all failed: the stand-in writes no JSON).
  assert "no eval_green_first.json" in proc.stdout and proc.stdout.count("-- eval_final") == 2


def test_pack_exports_trained_representations_and_untrained_ranges(tmp_path):
  # A stand-in python3: export_representation.py writes its two files into --out_dir.
  path = _stand_in_python(tmp_path, 'for a in "$@"; do case $a in --out_dir=*) d=${a#--out_dir=};'
                          ' mkdir -p "$d"; echo npz > "$d/params.npz"; echo "{}" > "$d/meta.json";;'
                          ' esac; done; echo "$@" >> "%s"' % (tmp_path / "calls"))
  runs = tmp_path / "visit"
  (runs / "rep_monet/checkpoints/2250").mkdir(parents=True)
  (runs / "representations/colour_segmentation").mkdir(parents=True)
  (runs / "representations/colour_segmentation/range_small.json").write_text("{}")
  (runs / "elsewhere").mkdir()
  os.symlink(runs / "elsewhere", runs / "representations/monet")  # a link: not copied again
  out = tmp_path / "out"
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = [c for c in (tmp_path / "calls").read_text().splitlines() if "export_rep" in c]
  assert calls == ["experiments/export_representation.py --workdir=%s/rep_monet "
                   "--out_dir=%s/exports/rep_monet" % (runs, runs)]
  with tarfile.open(out / "runs.tar.gz") as tar:
    names = set(tar.getnames())
  assert {"exports/rep_monet/params.npz", "./exports/rep_monet/meta.json",
          "./exports/colour_segmentation/range_small.json"} <= names, names
  assert not any("exports/monet" in n for n in names)


def test_a_pack_over_the_return_limit_travels_in_parts(tmp_path):
  # The device tool returns files of at most 16 MiB (session 37's pack was 26.5 MB).
  path = _stand_in_python(tmp_path, ":")
  runs = tmp_path / "visit"
  (runs / "agent_lift").mkdir(parents=True)
  (runs / "agent_lift/chunks.csv").write_text(os.urandom(6000).hex())  # 12 kB, ~6 kB gzipped
  out = tmp_path / "out"
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PATH=path,
                PACK_PART_BYTES="5000")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  parts = sorted(p.name for p in out.iterdir() if p.name.startswith("runs.tar.gz"))
  assert parts[:2] == ["runs.tar.gz.partaa", "runs.tar.gz.partab"], parts
  assert all((out / p).stat().st_size <= 5000 for p in parts)
  whole = tmp_path / "whole.tar.gz"
  whole.write_bytes(b"".join((out / p).read_bytes() for p in parts))
  with tarfile.open(whole) as tar:
    assert "./agent_lift/chunks.csv" in tar.getnames()
  # A later pack under the limit leaves no stale part beside its tarball.
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert sorted(p.name for p in out.iterdir() if p.name.startswith("runs")) == ["runs.tar.gz"]


def test_a_pack_cut_off_among_its_exports_still_returns_the_measurements(tmp_path):
  # Session 35: a timed pack 20 s before the call's limit was cut off while exporting, and
  # returned nothing. The stand-in exporter outlasts the limit; the CSVs come back all the same.
  path = _stand_in_python(tmp_path, 'case "$*" in *export_representation*) sleep 20;; esac')
  runs = tmp_path / "visit"
  (runs / "rep_monet/checkpoints/2250").mkdir(parents=True)
  (runs / "rep_monet/log.csv").write_text("step,loss\n2250,0.5\n")
  out = tmp_path / "out"
  proc = _suite(tmp_path, runs, out, "pack", limit_s=4, PACK_CHECKPOINTS="0", PATH=path)
  assert proc.returncode == 124, proc.stdout + proc.stderr  # cut off, as on the device
  with tarfile.open(out / "runs.tar.gz") as tar:
    assert "./rep_monet/log.csv" in tar.getnames()


def test_study_takes_an_earlier_visits_exports(tmp_path):
  """REPS_FROM: exported models stand in for untrained workdirs; this visit's win."""
  path = _stand_in_python(tmp_path, ":")
  reps = tmp_path / "docs_reps"
  for d in ("rep_monet", "rep_transporter", "colour_segmentation"):
    (reps / d).mkdir(parents=True)
  runs = tmp_path / "visit"
  (runs / "rep_transporter").mkdir(parents=True)  # trained this visit
  proc = _suite(tmp_path, runs, tmp_path / "out", "study", REPS_FROM=str(reps), PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert os.readlink(runs / "rep_monet") == str(reps / "rep_monet")
  assert not os.path.islink(runs / "rep_transporter")
  links = runs / "representations"
  assert os.readlink(links / "monet") == "../rep_monet"
  assert os.readlink(links / "transporter") == "../rep_transporter"
  assert os.readlink(links / "colour_segmentation") == str(reps / "colour_segmentation")


def test_untrained_ranges_go_where_run_sweep_looks(tmp_path):
  path = _stand_in_python(tmp_path, 'echo "$@" >> "%s"' % (tmp_path / "calls"))
  runs = tmp_path / "visit"
  proc = _suite(tmp_path, runs, tmp_path / "out", "untrained_ranges", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = [c for c in (tmp_path / "calls").read_text().splitlines() if "embedding_range" in c]
  got = sorted(c.split("--model=")[1].split()[0] + ":" + c.split("--size=")[1].split()[0] + ":"
               + os.path.relpath(c.split("--representation_dir=")[1].split()[0], runs)
               for c in calls)
  assert got == ["colour_segmentation:medium:representations/colour_segmentation",
                 "colour_segmentation:small:representations/colour_segmentation",
                 "random_projection:medium:representations/random_projection_medium",
                 "random_projection:small:representations/random_projection_small"]
  # the directories run_sweep.py --missing_ranges names for these models
  sys.path.insert(0, ROOT)
  from experiments import sweeps  # pylint: disable=import-outside-toplevel
  dirs = {r.representation_dir(str(runs / "representations"))
          for r in sweeps.resolve("aux_tasks")[1] if r.representation in
          ("colour_segmentation", "random_projection")}
  assert dirs <= {str(runs / "representations" / d) for d in
                  ("colour_segmentation", "random_projection_small", "random_projection_medium")}
  assert dirs


def test_share_probe_reports_each_job(tmp_path):
  """share_probe: one line per job, ok or FAILED with the error (on CPU: no XLA pool)."""
  env = dict(os.environ, RUNS=str(tmp_path / "runs"), OUT=str(tmp_path / "out"),
             STAGES="share_probe", PROBE_JOBS="2", PROBE_HOLD_S="0", PROBE_ENVS="0",
             JAX_PLATFORMS="cpu", XLA_FLAGS="--xla_cpu_use_fusion_emitters=false")
  for name in ("JAX_COMPILATION_CACHE_DIR", "XLA_PYTHON_CLIENT_MEM_FRACTION",
               "XLA_PYTHON_CLIENT_PREALLOCATE"):
    env.pop(name, None)
  proc = subprocess.run(["bash", SUITE], cwd=ROOT, env=env, capture_output=True, text=True,
                        timeout=300)
  assert proc.returncode == 0, proc.stderr[-2000:]
  assert "share_probe: 2 jobs at once, MPS=0" in proc.stdout
  lines = (tmp_path / "runs" / "share_probe.txt").read_text().splitlines()
  assert [line.split(":")[0] for line in lines] == ["probe 1 ok", "probe 2 ok"], lines
  # Each took a study job's share of two (run_sweep.memory_share).
  assert all("(MEM_FRACTION=0.350, PREALLOCATE=false), 0 envs stepped" in l for l in lines), lines
  # A job that cannot get its device says why.
  env.update(JAX_PLATFORMS="no_such_platform", PROBE_JOBS="1", RUNS=str(tmp_path / "runs2"))
  proc = subprocess.run(["bash", SUITE], cwd=ROOT, env=env, capture_output=True, text=True,
                        timeout=300)
  assert "share_probe rc=1" in proc.stdout
  line = (tmp_path / "runs2" / "share_probe.txt").read_text().strip()
  assert line.startswith("probe 1 FAILED after") and "no_such_platform" in line, line


def test_pack_returns_each_study_runs_warm_start(tmp_path):
  """The study runs' warm starts travel in runs.tar.gz (collect_sweep.py folds them in)."""
  path = _stand_in_python(tmp_path, 'for a in "$@"; do case $a in --workdir=*) d=${a#--workdir=};'
                          ' echo npz > "$d/warm_start.npz";; esac; done; echo "$@" >> "%s"'
                          % (tmp_path / "calls"))
  runs = tmp_path / "visit"
  seeds = [runs / "sweeps/inputs/lift-state/seed_0", runs / "sweeps/inputs/lift-pixels/seed_0"]
  for seed in seeds:
    (seed / "checkpoints/81920").mkdir(parents=True)
    (seed / "episodes.csv").write_text("env_steps,wall_clock_s\n81920,30.0\n")
  (seeds[0] / "DONE").write_text('{"summary": {"env_steps": 81920}}')  # finished
  (runs / "sweeps/inputs/lift-monet-small/seed_0").mkdir(parents=True)  # failed: no checkpoint
  (tmp_path / "experiments").mkdir()  # the suite runs in the repo: it looks for the exporter
  (tmp_path / "experiments/export_warm_start.py").write_text("")
  out = tmp_path / "out"
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PACK_EXPORT_JOBS="1", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  calls = sorted(c for c in (tmp_path / "calls").read_text().splitlines() if "export_warm" in c)
  assert calls == sorted("experiments/export_warm_start.py --workdir=%s" % s for s in seeds)
  with tarfile.open(out / "runs.tar.gz") as tar:
    names = set(tar.getnames())
  for name in ("sweeps/inputs/lift-state/seed_0/warm_start.npz",
               "sweeps/inputs/lift-pixels/seed_0/warm_start.npz",
               "./sweeps/inputs/lift-state/seed_0/episodes.csv",
               "sweeps/inputs/lift-state/seed_0/DONE"):
    assert name in names, names
  assert "sweeps/inputs/lift-pixels/seed_0/DONE" not in names


def test_pack_exports_the_agents_warm_starts_at_once(tmp_path):
  """Each agent workdir's warm start is exported at the same time as the others' (session 41:
  one after another, two took the call's last 40 s and the final pack was cut off)."""
  marks = tmp_path / "marks"
  marks.mkdir()
  # The stand-in exporter marks its start, then waits (up to 10 s) for the other's mark.
  path = _stand_in_python(tmp_path, (
      'for a in "$@"; do case $a in --out=*) o=${a#--out=};; esac; done\n'
      'touch "%s/$(basename "$o")"; n=0\n'
      'while [ "$(ls "%s" | wc -l)" -lt 2 ] && [ $n -lt 100 ]; do sleep 0.1; n=$((n+1)); done\n'
      'mkdir -p "$(dirname "$o")"; [ $n -lt 100 ] && echo together > "$o" || echo alone > "$o"'
      % (marks, marks)))
  runs = tmp_path / "visit"
  for task in ("stack", "push"):
    (runs / ("agent_%s/checkpoints/4096" % task)).mkdir(parents=True)
  (tmp_path / "experiments").mkdir()
  (tmp_path / "experiments/export_warm_start.py").write_text("")
  out = tmp_path / "out"
  proc = _suite(tmp_path, runs, out, "pack", PACK_CHECKPOINTS="0", PACK_CACHE="0", PATH=path)
  assert proc.returncode == 0, proc.stdout + proc.stderr
  for task in ("stack", "push"):
    assert (runs / ("warm_starts/agent_%s.npz" % task)).read_text().strip() == "together"
  with tarfile.open(out / "runs.tar.gz") as tar:
    names = set(tar.getnames())
  assert {"warm_starts/agent_stack.npz", "warm_starts/agent_push.npz"} <= names, names


def _stand_in_nvidia_smi(tmp_path, busy_queries: int = 1000):
  """An nvidia-smi in tmp_path/bin: 12345 MiB in use, 87 % busy; process 4573 holds 8190 MiB for the first
  `busy_queries` per-process queries, then none."""
  count = tmp_path / "smi_queries"
  (tmp_path / "bin" / "nvidia-smi").write_text(
      '#!/bin/sh\ncase "$*" in\n'
      '  *utilization.gpu*) echo "12345 MiB, 87 %%";;\n'
      '  *query-gpu*) echo "12345 MiB";;\n'
      '  *query-compute-apps*) n=$(cat "%s" 2>/dev/null || echo 0); echo $((n + 1)) > "%s"\n'
      '    [ "$n" -lt %d ] && echo "4573, 8190 MiB";;\n'
      'esac\n' % (count, count, busy_queries))
  (tmp_path / "bin" / "nvidia-smi").chmod(0o755)


def test_the_gpu_memory_monitor_samples_the_visit_and_stops_with_it(tmp_path):
  path = _stand_in_python(tmp_path, "sleep 2")
  _stand_in_nvidia_smi(tmp_path)
  out = tmp_path / "out"
  proc = _suite(tmp_path, tmp_path / "visit", out, "popbench", PATH=path, GPU_MONITOR_S="1")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  lines = (out / "gpu_memory.txt").read_text().splitlines()
  assert len(lines) >= 2, lines  # one at the start, more while the stand-in job runs
  assert all(line.endswith("12345 MiB, 87 % | 4573, 8190 MiB;") for line in lines), lines
  time.sleep(2.5)  # the monitor stopped with the suite: no sample after it
  assert len((out / "gpu_memory.txt").read_text().splitlines()) == len(lines)


def _sweep_calls(tmp_path):
  return [line for line in (tmp_path / "calls").read_text().splitlines() if "run_sweep.py" in line
          and "--missing_ranges" not in line]


def test_a_study_whose_jobs_fail_under_mps_goes_on_without_it(tmp_path):
  """Jobs that fail under MPS (session 37: one crash takes the MPS server and the rest) stop
  MPS; the sweep runs again without it for what is left of the stage's time."""
  calls = tmp_path / "calls"
  path = _stand_in_python(tmp_path, (
      'case "$*" in *--missing_ranges*) exit 0;; esac\n'
      'echo "MPS=${CUDA_MPS_PIPE_DIRECTORY:-off} $*" >> "%s"\n'
      'case "$*" in *run_sweep.py*) if [ -n "${CUDA_MPS_PIPE_DIRECTORY:-}" ]; then\n'
      '  echo "sweep inputs:lift:small: 0 done, 0 skipped, 0 incomplete, 7 failed"\n'
      'else echo "sweep inputs:lift:small: 0 done, 0 skipped, 7 incomplete, 0 failed"; fi;; esac'
      % calls))
  bin_dir = tmp_path / "bin"
  (bin_dir / "nvidia-cuda-mps-control").write_text(
      '#!/bin/sh\necho "mps-control $* $(cat 2>/dev/null | head -c 20)" >> "%s"\n' % calls)
  (bin_dir / "nvidia-cuda-mps-control").chmod(0o755)
  # The failed jobs still hold GPU memory for the first two queries after MPS quits.
  _stand_in_nvidia_smi(tmp_path, busy_queries=2)
  runs = tmp_path / "visit"
  proc = _suite(tmp_path, runs, tmp_path / "out", "study", MPS="1", PATH=path,
                STUDY="inputs:lift:small", STUDY_TIMEOUT="500", STUDY_RUN_S="450")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert "GPU memory in use after 2 s: 12345 MiB" in proc.stdout
  sweeps = _sweep_calls(tmp_path)
  assert len(sweeps) == 2, sweeps
  assert sweeps[0].startswith("MPS=/tmp/mps_pipe ") and "--stop_after_s=450" in sweeps[0]
  # The second run: MPS stopped first, no MPS pipe, the jobs' own stop and the timeout shortened
  # by the seconds the first took (none here, beyond rounding) and the 2 s waited for the memory.
  assert sweeps[1].startswith("MPS=off ")
  stop_s = int(sweeps[1].split("--stop_after_s=")[1].split()[0])
  assert 443 <= stop_s <= 448, sweeps[1]
  lines = calls.read_text().splitlines()
  quit_at = lines.index(next(l for l in lines if l.startswith("mps-control") and "quit" in l))
  assert lines.index(sweeps[1]) > quit_at
  assert "jobs failed under MPS; MPS off" in proc.stdout
  assert "run_sweep (no MPS) rc=0" in proc.stdout
  # Too little of the jobs' own stop left (STUDY_RUN_S under STUDY_MPS_RETRY_S): no second run.
  calls.write_text("")
  proc = _suite(tmp_path, tmp_path / "visit2", tmp_path / "out2", "study", MPS="1", PATH=path,
                STUDY="inputs:lift:small", STUDY_TIMEOUT="500", STUDY_RUN_S="100")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert len(_sweep_calls(tmp_path)) == 1 and "MPS off" not in proc.stdout


def test_a_study_under_mps_without_failures_runs_once(tmp_path):
  calls = tmp_path / "calls"
  path = _stand_in_python(tmp_path, (
      'case "$*" in *--missing_ranges*) exit 0;; esac\necho "$*" >> "%s"\n'
      'echo "sweep inputs:lift:small: 0 done, 0 skipped, 7 incomplete, 0 failed"' % calls))
  bin_dir = tmp_path / "bin"
  (bin_dir / "nvidia-cuda-mps-control").write_text("#!/bin/sh\ncat > /dev/null\n")
  (bin_dir / "nvidia-cuda-mps-control").chmod(0o755)
  proc = _suite(tmp_path, tmp_path / "visit", tmp_path / "out", "study", MPS="1", PATH=path,
                STUDY="inputs:lift:small")
  assert proc.returncode == 0, proc.stdout + proc.stderr
  assert len(_sweep_calls(tmp_path)) == 1 and "MPS off" not in proc.stdout


def test_warp_loads_counts_cached_and_compiled_modules(tmp_path):
  log = tmp_path / "agent_push.log"
  log.write_text(
      "Module mujoco.mjx.warp.ffi 4443472 load on device 'cuda:0' took 668.49 ms  (compiled)\n"
      "Module ccd_kernel_builder__locals__ccd_kernel_7f4e6daa 7f4e6da load on device 'cuda:0' "
      "took 51398.96 ms  (compiled)\n"
      "Module _solve_done__locals__kernel_a3902419 a390241 load on device 'cuda:0' took 0.52 ms"
      "  (cached)\n"
      "step 4096: success 0.1\n")
  proc = subprocess.run(["bash", os.path.join(ROOT, "tools", "device", "warp_loads.sh"), str(log),
                         str(tmp_path / "missing.log")], capture_output=True, text=True,
                        timeout=30)
  assert proc.returncode == 0, proc.stderr
  assert proc.stdout == ("%s: warp modules: 1 loaded from the cache, 2 compiled (52 s)\n" % log)
