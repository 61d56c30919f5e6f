"""Sweep definitions: slices, and every run expands to flags train_agent accepts."""

import subprocess
import sys

import pytest

from tests.experiments._load import ROOT, load

sweeps = load("run_sweep").sweeps


def test_studies_match_the_paper():
  reg = sweeps.registry()
  assert set(reg) == {"inputs", "aux_tasks", "scheduling", "small_dims", "aux_undefined", "toy"}
  # inputs: 3 tasks x (state, pixels + 5 representations x 3 sizes).
  assert len(reg["inputs"].runs) == 3 * (2 + 5 * 3)
  # aux_tasks: 3 tasks x (handcrafted, none + 5 representations x small / medium).
  assert len(reg["aux_tasks"].runs) == 3 * (2 + 5 * 2)
  assert all("--inputs=state" in r.flags for r in reg["aux_tasks"].runs)
  sched = reg["scheduling"]
  sizes = sorted({int(f.split("=")[1]) for r in sched.runs for f in r.flags
                  if f.startswith("--representation_size=")})
  assert sizes == [2, 4, 8, 16]  # 4, 8, 16, 32 generated tasks
  assert {r.tag["scheduler"] for r in sched.runs} == {"uniform", "sacq_improved"}


def test_small_dims_shares_the_inputs_runs_and_names_its_dims():
  """small_dims: the inputs sweep's lift state / Small runs, flag for flag (so run_sweep trains
  them once), plus MONet and Transporter on their green y, z dims."""
  reg = sweeps.registry()
  inputs = {r.name: r.flags for r in reg["inputs"].runs}
  runs = {r.name: r for r in reg["small_dims"].runs}
  shared = {"lift-state", "lift-monet-small", "lift-transporter-small",
            "lift-colour_segmentation-small"}
  assert set(runs) == shared | {"lift-monet-small_yz", "lift-transporter-small_yz"}
  assert all(runs[n].flags == inputs[n] for n in shared)
  assert runs["lift-monet-small_yz"].flag("representation_dims") == "80,56"
  assert runs["lift-transporter-small_yz"].flag("representation_dims") == "19,13"
  assert not runs["lift-monet-small_yz"].flag("representation_size")
  _, chosen = sweeps.resolve("small_dims:small_yz")
  assert {r.name for r in chosen} == {"lift-state", "lift-monet-small_yz",
                                      "lift-transporter-small_yz"}


def test_slices():
  _, runs = sweeps.resolve("scheduling:16")
  assert [r.tag["scheduler"] for r in runs] == ["uniform", "sacq_improved"]
  assert all("--representation_size=8" in r.flags for r in runs)
  # The device suite's default slice: the scheduling study's domain is a slice too.
  _, runs = sweeps.resolve("scheduling:lift")
  assert len(runs) == 8 and all("--task=lift" in r.flags for r in runs)
  _, runs = sweeps.resolve("inputs:lift:small")
  names = {r.name for r in runs}
  assert {"lift-state", "lift-pixels", "lift-monet-small"} <= names  # baselines in every row
  assert len(names) == 2 + 5 and all(n.startswith("lift-") for n in names)
  # '-part' drops a slice (the pixel baseline's 35 GiB replay runs apart from the rest).
  _, runs = sweeps.resolve("inputs:lift:small:-pixels")
  assert {r.name for r in runs} == names - {"lift-pixels"}
  _, runs = sweeps.resolve("inputs:lift:-small:pixels")
  assert [r.name for r in runs] == []  # the pixel baseline is in every size's row
  with pytest.raises(ValueError, match="unknown slice 'pixel'"):
    sweeps.resolve("inputs:lift:-pixel")
  _, runs = sweeps.resolve("aux_tasks:push:none")
  assert [r.name for r in runs] == ["push-none"]
  assert len(sweeps.resolve("inputs")[1]) == len(sweeps.registry()["inputs"].runs) == 51
  with pytest.raises(ValueError, match="unknown slice"):
    sweeps.resolve("inputs:lfit")
  with pytest.raises(ValueError, match="unknown sweep"):
    sweeps.resolve("input")


def test_representation_dirs_match_the_library():
  from repmatters import representations
  trainable = {n for n in sweeps.REPRESENTATIONS
               if representations.make(n, size="full", image_size=64).trainable}
  assert trainable == set(sweeps.TRAINED)
  entangled = set(sweeps.REPRESENTATIONS) - set(representations.DISENTANGLED)
  assert entangled == set(sweeps.PER_SIZE_MODEL)
  runs = {r.name: r for r in sweeps.registry()["inputs"].runs}
  assert runs["lift-monet-small"].representation_dir("R") == "R/monet"
  assert runs["lift-beta_vae_entangled-small"].representation_dir("R") == "R/beta_vae_entangled_small"
  assert runs["lift-colour_segmentation-full"].representation_dir("R") == ""
  # Tasks generated from an untrained model still need its embedding range on the dataset.
  aux = {r.name: r for r in sweeps.registry()["aux_tasks"].runs}
  assert aux["lift-colour_segmentation-small"].representation_dir("R") == "R/colour_segmentation"
  assert aux["lift-random_projection-medium"].representation_dir("R") == "R/random_projection_medium"
  assert aux["lift-none"].representation_dir("R") == ""
  assert runs["lift-state"].representation_dir("R") == ""


# Run in a child process: train_agent defines its flags on absl's global FLAGS when imported,
# and another binary's module-level flags (generate_dataset's --num_envs) in the same pytest
# worker would clash with them.
_PARSE_EVERY_RUN = """
import sys
sys.path.insert(0, "experiments")
from absl import flags
import train_agent  # noqa: F401  (defines its flags)
from run_sweep import sweeps
fv = flags.FLAGS
count = 0
for sweep in sweeps.registry().values():
  for run in sweep.runs:
    argv = run.train_flags(1, sweep.budget, "/tmp/w", "R")
    fv(["train_agent"] + argv)  # raises on an unknown flag or a bad enum / int
    assert fv.workdir == "/tmp/w" and fv.seed == 1, run.name
    assert fv.total_env_steps == sweep.budget.env_steps, run.name
    assert fv.task == run.tag.get("task", fv.task), run.name
    assert fv.task in ("lift", "stack", "push", "point_mass"), run.name
    if run.representation in sweeps.TRAINED:
      assert fv.representation_dir.startswith("R/"), run.name
    fv.unparse_flags()
    count += 1
print("parsed", count)
"""


def test_every_run_parses_as_train_agent_flags():
  proc = subprocess.run([sys.executable, "-c", _PARSE_EVERY_RUN], cwd=ROOT, capture_output=True,
                        text=True, timeout=300, check=False)
  assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-3000:]
  total = sum(len(s.runs) for s in sweeps.registry().values())
  assert proc.stdout.split()[-1] == str(total)


def test_input_runs_are_runnable():
  for run in sweeps.registry()["inputs"].runs:
    assert sweeps.check_run(run) == [], run.name
  problems = sweeps.check_run(sweeps.resolve("inputs:lift:monet:small")[1][0], "/nonexistent",
                              check_files=True)
  assert len(problems) == 1 and "no representation checkpoint" in problems[0]


def test_aux_and_scheduling_runs_are_runnable():
  for name in ("aux_tasks", "scheduling"):
    for run in sweeps.registry()[name].runs:
      assert sweeps.check_run(run) == [], run.name


def test_generated_tasks_need_their_embedding_range(tmp_path):
  """An aux-task run is runnable only once embedding_range.py wrote the range it reads."""
  run = sweeps.resolve("aux_tasks:lift:small:colour_segmentation")[1][0]
  problems = sweeps.check_run(run, str(tmp_path), check_files=True)
  assert len(problems) == 1 and "no embedding range for small tasks" in problems[0]
  (tmp_path / "colour_segmentation").mkdir()
  (tmp_path / "colour_segmentation" / "range_small.json").write_text("{}")
  assert sweeps.check_run(run, str(tmp_path), check_files=True) == []


def test_aux_undefined_adds_one_run_beside_the_aux_tasks_sweeps_own():
  """Its baselines and the literal-formula run carry the aux_tasks sweep's flags (so a queue of
  both trains them once); only the no_reward run is new."""
  reg = sweeps.registry()
  own = {r.flags for r in reg["aux_tasks"].runs}
  runs = reg["aux_undefined"].runs
  assert [r.tag["condition"] for r in runs] == [
      "handcrafted", "none", "colour_segmentation", "colour_segmentation_no_reward"]
  assert all(r.flags in own for r in runs[:3]) and runs[3].flags not in own
  assert runs[3].flag("aux_undefined") == "no_reward"
  assert runs[3].flag("aux_tasks") == "colour_segmentation"
