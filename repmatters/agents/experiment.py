"""Builds (config, env, inputs) from an experiment spec shared by the train and eval binaries.

A spec is a JSON-able dict of the training binary's flags; it is written to
`<workdir>/experiment.json` so evaluation and resumption rebuild exactly the same agent.
"""

import dataclasses
import json
import os
from typing import Any, Dict, List, Optional, Tuple

from repmatters.agents.config import Config, parse_override
from repmatters.agents.inputs import (AgentInputs, RepresentationNotReady, feature_control_tasks,
                                      handcrafted_tasks, load_representation, make_inputs,
                                      sparse_main_task)
from repmatters.agents.point_mass import PointMass
from repmatters.overrides import split_assignment

SPEC_FILE = "experiment.json"


@dataclasses.dataclass
class Spec:
  task: str = "lift"
  inputs: str = "state"  # state | pixels | <representation name>
  scheduler: str = "sacq_improved"
  aux_tasks: str = "handcrafted"  # handcrafted | <representation name>
  # What a generated task pays on a frame where its dimension has no value (colour segmentation:
  # the colour is out of view): 'paper' the appendix formula on the value as read (an empty
  # mask's 0), 'no_reward' nothing.
  aux_undefined: str = "paper"
  num_envs: int = 256
  seed: int = 0
  representation_dir: str = ""
  representation_size: int = 0
  # Indices into the full embedding, in place of a size's selection (empty: the size's own).
  representation_dims: List[int] = dataclasses.field(default_factory=list)
  cameras: List[str] = dataclasses.field(default_factory=list)
  image_size: int = 64
  episode_length: int = 0  # 0: the env's default
  overrides: List[str] = dataclasses.field(default_factory=list)
  physics: str = "auto"  # MJX backend of the sim domains: auto | jax | warp
  # Sim config settings, name=value (repmatters.sim.env.default_config), e.g. impratio=1.
  env_overrides: List[str] = dataclasses.field(default_factory=list)

  def __post_init__(self):
    # A push spec names its initial layout, so that a later change of the default cannot change
    # what a workdir trains on (`_pin_push_layout`); a pixel spec names its cameras likewise.
    self.env_overrides = _pin_push_layout(self.task, self.env_overrides, "unsolved")
    if self.inputs == "pixels" and not self.cameras:
      self.cameras = list(PIXEL_CAMERAS)

  def to_dict(self) -> Dict[str, Any]:
    return dataclasses.asdict(self)

  @classmethod
  def from_dict(cls, values: Dict[str, Any]) -> "Spec":
    names = {f.name for f in dataclasses.fields(cls)}
    kept = {k: v for k, v in values.items() if k in names}
    if "env_overrides" not in values:   # written before the field existed: that physics
      kept["env_overrides"] = list(LEGACY_ENV_OVERRIDES)
    # Push specs written before 2026-12-19 trained on the lift / stack layout.
    kept["env_overrides"] = _pin_push_layout(kept.get("task", "lift"), kept["env_overrides"],
                                             "shared")
    # Pixel specs written before 2026-12-21 (session 37) named no cameras and saw three.
    if kept.get("inputs") == "pixels" and not kept.get("cameras"):
      kept["cameras"] = list(LEGACY_PIXEL_CAMERAS)
    return cls(**kept)


def _pin_push_layout(task: str, env_overrides: List[str], layout: str) -> List[str]:
  """env_overrides with push_layout=<layout> added for push when it names none."""
  overrides = list(env_overrides)
  if task == "push" and not any(_setting_name(o) == "push_layout" for o in overrides):
    overrides.append("push_layout=" + layout)
  return overrides


def _setting_name(env_override: str) -> str:
  return split_assignment(env_override, "env override")[0]


def with_env_overrides(spec: Spec, env_overrides: List[str]) -> Spec:
  """The spec with these sim settings (name=value) set or replaced; the settings it names no
  new value for (push's layout, a legacy run's solver iterations) stay as the run trained."""
  given = {_setting_name(o) for o in env_overrides}
  kept = [o for o in spec.env_overrides if _setting_name(o) not in given]
  return dataclasses.replace(spec, env_overrides=kept + list(env_overrides))


# The pixel agent sees the one third-person 64 px camera the paper's agents see (its section 4),
# the image the representations embed, so that pixels and representations as inputs compare on
# one view. Until session 37 it saw three (a policy and critic 3x wider in their first layer:
# a 17.6 MB warm start, more than the device tool carries beside the tree).
PIXEL_CAMERAS = ("front_left",)
LEGACY_PIXEL_CAMERAS = ("front_left", "front_right", "back_left")

# The sim settings of specs written before `env_overrides` existed (sessions 1-9): MuJoCo's
# default impratio, under which a held cube creeps out of the gripper (BUILD_NOTES.md "Grasp
# slip"), and 5 solver iterations.
LEGACY_ENV_OVERRIDES = ("impratio=1", "solver_iterations=5")


def write_spec(workdir: str, spec: Spec) -> None:
  os.makedirs(workdir, exist_ok=True)
  with open(os.path.join(workdir, SPEC_FILE), "w") as f:
    json.dump(spec.to_dict(), f, indent=2, sort_keys=True)


def read_spec(workdir: str) -> Optional[Spec]:
  path = os.path.join(workdir, SPEC_FILE)
  if not os.path.exists(path):
    return None
  with open(path) as f:
    return Spec.from_dict(json.load(f))


def needs_cameras(spec: Spec) -> bool:
  return spec.inputs != "state" or spec.aux_tasks not in ("handcrafted", "none")


def spec_cameras(spec: Spec) -> Tuple[str, ...]:
  """The cameras a spec's env renders: those it names (a pixel spec always names its own,
  PIXEL_CAMERAS unless given), else the front_left camera that a representation (inputs or
  generated tasks) embeds (load_representation's camera 0, the one they are trained on)."""
  return tuple(spec.cameras) or ("front_left",)


PHYSICS = ("auto", "jax", "warp")
AUX_UNDEFINED = ("paper", "no_reward")


def physics_impl(spec: Spec) -> str:
  """The MJX backend to build ('auto': the env picks MuJoCo Warp on a GPU, else JAX), for one
  seed or a population (population.py steps all members' worlds as one flat batch)."""
  if spec.physics not in PHYSICS:
    raise ValueError("physics must be one of %s, got %r" % (PHYSICS, spec.physics))
  return spec.physics


def check(spec: Spec) -> None:
  """Raises ValueError for a spec whose task, inputs, auxiliary tasks, sizes, backend, config
  overrides or env overrides are bad, before a workdir records it (no model is loaded)."""
  from repmatters import sim  # pylint: disable=g-import-not-at-top
  tasks = ("point_mass",) + sim.TASK_DOMAINS
  if spec.task not in tasks:
    raise ValueError("unknown task %r: choose one of %s" % (spec.task, ", ".join(tasks)))
  if spec.inputs not in ("state", "pixels"):
    _representation_name("inputs", spec.inputs, "state, pixels")
  if spec.aux_tasks not in ("handcrafted", "none"):
    _representation_name("aux_tasks", spec.aux_tasks, "handcrafted, none")
  if spec.aux_undefined not in AUX_UNDEFINED:
    raise ValueError("--aux_undefined=%r: choose one of %s"
                     % (spec.aux_undefined, ", ".join(AUX_UNDEFINED)))
  if spec.aux_undefined != "paper" and spec.aux_tasks in ("handcrafted", "none"):
    raise ValueError("--aux_undefined=%s is about generated tasks: it needs --aux_tasks=<a "
                     "representation>, not %r" % (spec.aux_undefined, spec.aux_tasks))
  for name, low in (("num_envs", 1), ("image_size", 1), ("episode_length", 0),
                    ("representation_size", 0)):
    if getattr(spec, name) < low:
      raise ValueError("--%s=%d must be >= %d" % (name, getattr(spec, name), low))
  _check_dims(spec)
  physics_impl(spec)
  make_config(spec)
  if spec.task != "point_mass":
    sim.env.parse_overrides(spec.env_overrides)


def _check_dims(spec: Spec) -> None:
  dims = list(spec.representation_dims)
  if not dims:
    return
  if spec.representation_size:
    raise ValueError("--representation_dims=%s and --representation_size=%d both choose the "
                     "embedding's dims: pass one" % (",".join(map(str, dims)),
                                                     spec.representation_size))
  if spec.inputs in ("state", "pixels") and spec.aux_tasks in ("handcrafted", "none"):
    raise ValueError("--representation_dims=%s needs a representation as --inputs or "
                     "--aux_tasks" % ",".join(map(str, dims)))
  if any(int(d) < 0 for d in dims) or len(set(dims)) != len(dims):
    raise ValueError("--representation_dims=%s must be distinct indices >= 0 into the full "
                     "embedding" % ",".join(map(str, dims)))


def _representation_name(flag: str, name: str, others: str) -> None:
  from repmatters import representations  # pylint: disable=g-import-not-at-top
  try:
    representations.canonical_name(name)
  except ValueError as e:
    raise ValueError("--%s=%r is neither %s nor a representation: %s" % (flag, name, others, e)
                     ) from None


def make_env(spec: Spec, with_cameras: Optional[bool] = None):
  """The single env of the spec ('point_mass' or a repmatters.sim domain)."""
  impl = physics_impl(spec)
  with_cameras = needs_cameras(spec) if with_cameras is None else with_cameras
  if spec.task == "point_mass":
    if spec.env_overrides and tuple(spec.env_overrides) != LEGACY_ENV_OVERRIDES:
      raise ValueError("point_mass has no sim config to override: %s" % spec.env_overrides)
    kwargs = {"image_size": spec.image_size if with_cameras else 0}
    if spec.episode_length:
      kwargs["episode_length"] = spec.episode_length
    return PointMass(**kwargs)
  from repmatters import sim  # pylint: disable=g-import-not-at-top
  kwargs = {"impl": impl}
  kwargs.update(sim.env.parse_overrides(spec.env_overrides))
  if with_cameras:
    kwargs["cameras"] = spec_cameras(spec)
    kwargs["image_size"] = spec.image_size
    # Pixel agents store the qpos and re-render their cameras when they read it.
    kwargs["observe_qpos"] = spec.inputs == "pixels"
  if spec.episode_length:
    kwargs["episode_length"] = spec.episode_length
  return sim.make_env(spec.task, **kwargs)


def make_config(spec: Spec) -> Config:
  pixels = spec.inputs == "pixels"
  config = Config(
      inputs=spec.inputs if spec.inputs in ("state", "pixels") else "embedding",
      scheduler=spec.scheduler,
      num_envs=spec.num_envs,
      batch_size=64 if pixels else 512,
      replay_capacity=1_000_000 if pixels else 3_000_000)
  for assignment in spec.overrides:
    config = parse_override(config, assignment)
  return config.validate()


def build(spec: Spec, with_cameras: Optional[bool] = None) -> Tuple[Config, Any, AgentInputs]:
  """(config, env, inputs) of a spec; representation pieces are loaded when asked for."""
  config = make_config(spec)
  env = make_env(spec, with_cameras)
  embed = None
  if config.inputs == "embedding":
    # Untrained models (colour segmentation, random projection) need no directory as inputs.
    from repmatters import representations  # pylint: disable=g-import-not-at-top
    if not spec.representation_dir and representations.is_trained(spec.inputs):
      raise ValueError("--inputs=%s needs --representation_dir" % spec.inputs)
    embed, _ = load_representation(spec.inputs, spec.representation_dir,
                                   spec.representation_size or None, image_size=spec.image_size,
                                   dims=spec.representation_dims or None)
  tasks = handcrafted_tasks(env)
  if spec.aux_tasks == "none":
    tasks = sparse_main_task(env)
  elif spec.aux_tasks != "handcrafted":
    if not spec.representation_dir:
      raise ValueError("--aux_tasks=%s needs --representation_dir" % spec.aux_tasks)
    task_embed, rep = load_representation(spec.aux_tasks, spec.representation_dir,
                                          spec.representation_size or None,
                                          image_size=spec.image_size,
                                          dims=spec.representation_dims or None)
    z_min, z_max = getattr(rep, "z_min", None), getattr(rep, "z_max", None)
    if z_min is None or z_max is None:
      raise RepresentationNotReady(
          "representation %r has no z_min / z_max (per-dimension range over the dataset), which "
          "the feature-control auxiliary tasks need: run experiments/embedding_range.py on its "
          "directory first%s" % (spec.aux_tasks, " (--size=full for --representation_dims)"
                                 if spec.representation_dims else ""))
    no_reward = spec.aux_undefined == "no_reward"
    if no_reward:
      task_embed = rep.obs_encode_defined  # obs -> (z, defined), one call on the frame
      if task_embed is None:
        raise ValueError("--aux_undefined=no_reward: representation %r gives every dimension a "
                         "value on every frame, so there is nothing to pay 0 for (it applies "
                         "to colour_segmentation)" % spec.aux_tasks)
    tasks = feature_control_tasks(env, task_embed, z_min, z_max)
    constant = [i for i in range(len(z_min)) if float(z_max[i]) - float(z_min[i]) <= 0]
    if constant:
      print("representation %r: dims %s never vary on the dataset and give no task"
            % (spec.aux_tasks, constant))
    print("auxiliary tasks from %r: %d generated + the main task%s"
          % (spec.aux_tasks, len(tasks.names) - 1,
             "; no reward where a dimension has no value" if no_reward else ""))
  return config, env, make_inputs(config, env, embed=embed, tasks=tasks)
