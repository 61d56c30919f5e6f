"""Declarative sweeps of the paper's studies, run by experiments/run_sweep.py.

A sweep is a list of `Run`s (a named set of experiments/train_agent.py flags plus tags that
place it in the paper's figure), a default `Budget` per run, and the figure layout. Named
slices select runs by tag value: `inputs:lift`, `inputs:lift:small`, `scheduling:16`. A run
whose tag is None for a key (e.g. the state / pixels baselines' size) belongs to every slice of
that key, as the paper draws it in every panel.

Studies: `inputs` (Figure 4 and the appendix's input figure), `aux_tasks` (Figure 5),
`scheduling` (the scheduling figures), `small_dims` (which two dims make a Small input; not
the paper's), `aux_undefined` (colour segmentation's tasks without pay for a colour out of view;
not the paper's) and `toy` (point_mass smoke test of the runner).
"""

import dataclasses
import os
from typing import Dict, List, Optional, Sequence, Tuple

# Representation names of repmatters.representations used by the studies (paper Sec. 3).
REPRESENTATIONS = ("monet", "transporter", "beta_vae_entangled", "colour_segmentation",
                   "random_projection")
# Trained models need a checkpoint (experiments/train_representation.py --workdir); the
# entangled ones are a separate model per size (paper: "we train a separate model for each
# variant"), the disentangled ones one full model whose dims are sub-selected.
TRAINED = ("monet", "transporter", "beta_vae_entangled")
PER_SIZE_MODEL = ("beta_vae_entangled", "random_projection")
SIZE_DIMS = {"small": 2, "medium": 16, "full": 0}  # train_agent --representation_size
TASKS = ("lift", "stack", "push")


def is_trained(name: str) -> bool:
  """Whether `name` needs a checkpoint (a study model in TRAINED, or a registered trainable one)."""
  if name in REPRESENTATIONS or not name:
    return name in TRAINED
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  return representations.is_trained(name)


def is_per_size_model(name: str) -> bool:
  """Whether `name` has a model per size (<root>/<name>_<size>) rather than one full model."""
  if name in REPRESENTATIONS or not name:
    return name in PER_SIZE_MODEL
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  return not representations.selects_dims(name)


@dataclasses.dataclass(frozen=True)
class Budget:
  """Env steps (over all envs) and parallel envs of every run of a sweep."""
  env_steps: int
  num_envs: int


@dataclasses.dataclass(frozen=True)
class Run:
  """One condition: train_agent flags (without workdir / seed / budget) and figure tags."""
  name: str
  flags: Tuple[str, ...]
  tags: Tuple[Tuple[str, Optional[str]], ...]
  representation: str = ""  # name whose checkpoint --representation_dir points at ("": none)
  representation_size: str = "full"  # which checkpoint of a per-size model

  @property
  def tag(self) -> Dict[str, Optional[str]]:
    return dict(self.tags)

  def flag(self, name: str, default: str = "") -> str:
    """The value of train_agent flag --name in this run's flags (default: not set)."""
    for flag in self.flags:
      key, _, value = flag[2:].partition("=")
      if key == name:
        return value
    return default

  def range_size(self) -> str:
    """Size name of the embedding range its generated tasks read (range_<size>.json): that of
    --representation_size (2 dims: small; 1..16: medium; 0: full), which for a one-model
    representation need not be `representation_size` (the checkpoint's)."""
    from repmatters import representations  # pylint: disable=g-import-not-at-top
    return representations.size_name(int(self.flag("representation_size", "0")))

  @property
  def aux_from_representation(self) -> bool:
    """Whether the run's auxiliary tasks are generated from its representation."""
    return bool(self.representation) and "--aux_tasks=%s" % self.representation in self.flags

  def representation_dir(self, representation_root: str) -> str:
    """<root>/<name> (one model) or <root>/<name>_<size> (per-size models): the checkpoint of a
    trained model, and the embedding ranges (range_<size>.json, experiments/embedding_range.py)
    that generated tasks need; '' for runs that need neither (untrained model as inputs)."""
    if not self.representation or (not is_trained(self.representation)
                                   and not self.aux_from_representation):
      return ""
    sub = self.representation
    if is_per_size_model(self.representation):
      sub += "_" + self.representation_size
    return os.path.join(representation_root, sub)

  def train_flags(self, seed: int, budget: Budget, workdir: str,
                  representation_root: str = "runs/representations") -> List[str]:
    """The full train_agent argv (without the program) of (this run, seed)."""
    out = list(self.flags)
    rep_dir = self.representation_dir(representation_root)
    if rep_dir:
      out.append("--representation_dir=" + rep_dir)
    out += ["--seed=%d" % seed, "--num_envs=%d" % budget.num_envs,
            "--total_env_steps=%d" % budget.env_steps, "--workdir=" + workdir]
    return out


@dataclasses.dataclass(frozen=True)
class Layout:
  """Figure layout: panels by `rows` x `cols` tag values, one curve per `line` value."""
  cols: str
  rows: Optional[str] = None
  line: str = "condition"
  col_values: Tuple[str, ...] = ()
  row_values: Tuple[str, ...] = ()
  aggregate: bool = False  # extra panel: mean success over learning per condition
  title: str = ""


@dataclasses.dataclass(frozen=True)
class Sweep:
  name: str
  description: str
  runs: Tuple[Run, ...]
  budget: Budget
  layout: Layout
  slice_keys: Tuple[str, ...]

  def slices(self) -> Dict[str, List[str]]:
    """Slice value -> names of its runs (values are unique over the slice keys)."""
    out: Dict[str, List[str]] = {}
    for key in self.slice_keys:
      values = sorted({r.tag.get(key) for r in self.runs} - {None})
      for value in values:
        if value in out:
          raise ValueError("slice value %r of sweep %s is ambiguous" % (value, self.name))
        out[value] = [r.name for r in self.runs if r.tag.get(key) in (value, None)]
    return out

  def select(self, parts: Sequence[str]) -> List[Run]:
    """Runs in every named slice of `parts` (a slice value or a run name; '-<part>' drops
    that part's runs instead, e.g. inputs:lift:small:-pixels); all if empty."""
    slices = self.slices()
    names = [r.name for r in self.runs]
    keep = set(names)
    for part in parts:
      drop = part.startswith("-")
      value = part[1:] if drop else part
      if value in slices:
        chosen = set(slices[value])
      elif value in names:
        chosen = {value}
      else:
        raise ValueError("unknown slice %r of sweep %s; slices: %s (a leading '-' drops one)" %
                         (value, self.name, ", ".join(sorted(slices))))
      keep = keep - chosen if drop else keep & chosen
    return [r for r in self.runs if r.name in keep]


def make_run(name: str, tags: Dict[str, Optional[str]], representation: str = "",
             size: str = "full", **flag_values) -> Run:
  """A Run from train_agent flag values (keyword = flag name)."""
  flags = []
  for key, value in flag_values.items():
    if isinstance(value, (list, tuple)):
      flags += ["--%s=%s" % (key, v) for v in value]
    else:
      flags.append("--%s=%s" % (key, value))
  return Run(name=name, flags=tuple(flags), tags=tuple(sorted(tags.items())),
             representation=representation, representation_size=size)


def registry(extra_representations: Sequence[str] = ()) -> Dict[str, Sweep]:
  """The studies; `extra_representations` (registered with repmatters.representations.register)
  join the paper's in the inputs and auxiliary-task studies, each as its own condition."""
  from . import aux_tasks, aux_undefined, inputs, scheduling, small_dims, toy  # pylint: disable=import-outside-toplevel
  reps = REPRESENTATIONS + tuple(_check_extra(extra_representations))
  sweeps = [inputs.make(representations=reps), aux_tasks.make(representations=reps),
            scheduling.make(), small_dims.make(), aux_undefined.make(), toy.make()]
  return {s.name: s for s in sweeps}


def _check_extra(names: Sequence[str]) -> List[str]:
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  out = []
  for name in names:
    name = representations.canonical_name(name)   # unknown names fail here, with the hint
    if name in REPRESENTATIONS or name in out:
      raise ValueError("representation %r is in the studies already" % name)
    out.append(name)
  return out


def resolve(spec: str, extra_representations: Sequence[str] = ()) -> Tuple[Sweep, List[Run]]:
  """'name[:slice[:slice...]]' -> (sweep, selected runs)."""
  parts = spec.split(":")
  sweeps = registry(extra_representations)
  if parts[0] not in sweeps:
    raise ValueError("unknown sweep %r; sweeps: %s" % (parts[0], ", ".join(sorted(sweeps))))
  sweep = sweeps[parts[0]]
  return sweep, sweep.select([p for p in parts[1:] if p])


def check_run(run: Run, representation_root: str = "", check_files: bool = False) -> List[str]:
  """Reasons train_agent cannot run `run` as it is now (empty: none known).

  Checks representation names and sizes against repmatters.representations (what
  experiments/train_agent.py hands them to), and with `check_files` that trained
  representations have a checkpoint directory and generated tasks their embedding range.
  """
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  values = {key: run.flag(key) for key in ("inputs", "aux_tasks", "representation_size")}
  problems = []
  uses_rep = False
  size_name = None  # of --representation_size, when the run uses a representation and it is valid
  for key in ("inputs", "aux_tasks"):
    value = values.get(key, "")
    if value in ("", "state", "pixels", "handcrafted", "none"):
      continue
    uses_rep = True
    try:
      representations.canonical_name(value)
    except ValueError as e:
      problems.append("--%s=%s: %s" % (key, value, e))
  if uses_rep:
    size = int(values["representation_size"] or "0")
    try:
      size_name = representations.size_name(size)
    except ValueError as e:
      problems.append("--representation_size=%d: %s" % (size, e))
  if check_files and representation_root:
    rep_dir = run.representation_dir(representation_root)
    if rep_dir and is_trained(run.representation) and not os.path.isdir(rep_dir):
      problems.append("no representation checkpoint at %s (experiments/train_representation.py "
                      "--model=%s --workdir=%s)" % (rep_dir, run.representation, rep_dir))
    elif rep_dir and run.aux_from_representation and size_name is not None:
      if not os.path.exists(os.path.join(rep_dir, representations.ranges.RANGE_FILE % size_name)):
        problems.append("no embedding range for %s tasks at %s (experiments/embedding_range.py "
                        "--model=%s --size=%s --representation_dir=%s --dataset_dir=...)"
                        % (size_name, rep_dir, run.representation, size_name, rep_dir))
  return problems
