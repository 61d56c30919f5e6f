"""Every run of the studies builds (env, inputs, tasks) from the committed exports.

A GPU visit runs the studies with `REPS_FROM=docs/representations`; a run whose flags
train_agent cannot build fails there only after the machine has started (session 36: the
untrained models as inputs). This builds each distinct run on CPU without training it.
"""

import os

import pytest

from tests.experiments._load import ROOT, load

EXPORTS = os.path.join(ROOT, "docs", "representations")


def _link_exports(root):
  """`root/<name>` for each export, as experiments/device_suite.sh's study stage links them."""
  for entry in sorted(os.listdir(EXPORTS)):
    if entry == "rep_beta_vae_entangled":
      name = "beta_vae_entangled_full"
    elif entry.startswith("rep_beta_vae_entangled_size"):
      name = "beta_vae_entangled_" + entry[len("rep_beta_vae_entangled_size"):]
    elif entry.startswith("rep_"):
      name = entry[len("rep_"):]
    else:
      name = entry
    os.symlink(os.path.join(EXPORTS, entry), os.path.join(root, name))


@pytest.mark.skipif(not os.path.isdir(EXPORTS), reason="no exports in docs/representations")
def test_every_study_run_builds_from_the_exports(tmp_path):
  from repmatters.agents import experiment  # pylint: disable=g-import-not-at-top
  run_sweep = load("run_sweep")
  sweeps = run_sweep.sweeps
  root = tmp_path / "representations"
  root.mkdir()
  _link_exports(str(root))
  built, failures = set(), []
  for name in ("inputs", "aux_tasks", "scheduling", "small_dims"):
    sweep, runs = sweeps.resolve(name)
    assert runs
    for run in runs:
      argv = run.train_flags(0, sweep.budget, str(tmp_path / "w"), str(root))
      spec = run_sweep.launch_spec(argv, 0)
      key = (spec.task, spec.inputs, spec.aux_tasks, spec.representation_size,
             tuple(spec.representation_dims), spec.representation_dir)
      if key in built:
        continue
      built.add(key)
      assert not sweeps.check_run(run, str(root), check_files=True), run.name
      try:
        _, _, inputs = experiment.build(spec)
      except Exception as e:  # pylint: disable=broad-except
        failures.append("%s/%s: %s: %s" % (name, run.name, type(e).__name__, e))
        continue
      if spec.aux_tasks not in ("handcrafted", "none"):  # generated: min / max per varying dim
        assert len(inputs.task_names) > 1, run.name
  assert not failures, "\n".join(failures)
  assert len(built) > 30
