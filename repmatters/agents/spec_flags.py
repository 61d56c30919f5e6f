"""The absl flags of an experiment.Spec, shared by the binaries that build one from the command
line (experiments/train_agent.py, experiments/benchmark_agent.py)."""

from absl import flags

from repmatters.agents import experiment


def define(num_envs_help: str = "parallel envs") -> None:
  """Defines --task, --inputs, ... --physics (one per Spec field) on absl's FLAGS."""
  flags.DEFINE_string("task", "lift", "lift | stack | push | point_mass")
  flags.DEFINE_string("inputs", "state", "state | pixels (rendered from the stored qpos) | "
                      "<representation name>")
  flags.DEFINE_string("representation_dir", "", "directory of the frozen representation")
  flags.DEFINE_integer("representation_size", 0,
                       "embedding size of the representation (0: its own)")
  flags.DEFINE_list("representation_dims", [],
                    "indices into the representation's full embedding to use, in place of "
                    "--representation_size's selection (e.g. 80,56)")
  flags.register_validator("representation_dims", _are_indices,
                           "--representation_dims: give indices into the full embedding, e.g. "
                           "80,56")
  flags.DEFINE_string("aux_tasks", "handcrafted",
                      "handcrafted | none (sparse main task only) | <representation name>")
  flags.DEFINE_enum("aux_undefined", "paper", list(experiment.AUX_UNDEFINED),
                    "generated tasks on a frame where their dimension has no value (colour "
                    "segmentation: the colour out of view): paper = the appendix formula on the "
                    "value read (0 for an empty mask), no_reward = pay nothing")
  flags.DEFINE_enum("scheduler", "sacq_improved", ["uniform", "sacq", "sacq_improved"],
                    "intention scheduler")
  flags.DEFINE_integer("num_envs", 256, num_envs_help)
  flags.DEFINE_integer("seed", 0, "random seed")
  flags.DEFINE_list("cameras", [], "camera names for pixel / representation inputs")
  flags.DEFINE_integer("image_size", 64, "camera image size")
  flags.DEFINE_integer("episode_length", 0, "episode length (0: the env's default)")
  flags.DEFINE_multi_string("override", [], "Config field overrides, name=value")
  flags.DEFINE_multi_string("env_override", [], "sim config overrides, name=value (e.g. "
                            "impratio=1: repmatters.sim.env.default_config)")
  flags.DEFINE_enum("physics", "auto", list(experiment.PHYSICS),
                    "MJX backend: auto is MuJoCo Warp on a GPU where warp-lang imports, else JAX")


def spec_from_flags() -> experiment.Spec:
  """The Spec the flags `define` made give."""
  f = flags.FLAGS
  return experiment.Spec(
      task=f.task, inputs=f.inputs, scheduler=f.scheduler, aux_tasks=f.aux_tasks,
      aux_undefined=f.aux_undefined,
      num_envs=f.num_envs, seed=f.seed, representation_dir=f.representation_dir,
      representation_size=f.representation_size,
      representation_dims=[int(v) for v in f.representation_dims], cameras=list(f.cameras),
      image_size=f.image_size, episode_length=f.episode_length, overrides=list(f.override),
      physics=f.physics, env_overrides=list(f.env_override))


def _are_indices(values) -> bool:
  return all(v.strip().lstrip("-").isdigit() for v in values)
