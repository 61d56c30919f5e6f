"""Representations of one's own: register, make, train with the binaries, load for the agent."""

import csv
import dataclasses
import json
import os
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from repmatters import representations
from repmatters.agents import inputs as inputs_lib
from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass
from repmatters.representations import registry

REPO = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXAMPLE = os.path.join(REPO, "examples", "custom_representation.py")
NAME = "linear_autoencoder"


@pytest.fixture
def plugin_env(monkeypatch):
  """The example registered through $REPMATTERS_REPRESENTATIONS, as a binary would find it."""
  monkeypatch.setenv(registry.ENV_VAR, EXAMPLE)
  registry.load_plugins(force=True)
  yield
  registry.remove(NAME)


def _factory_for(name, size="full"):
  """A factory whose models are the example's, renamed `name` (and resized to `size`)."""
  registry._import_file(EXAMPLE, force=True)  # pylint: disable=protected-access
  base = registry.lookup(NAME)

  def factory(s, image_size=64, **overrides):
    return dataclasses.replace(base(s, image_size=image_size, **overrides), name=name, size=size)
  return factory


def test_register_checks_names_and_what_the_factory_makes(monkeypatch):
  monkeypatch.setenv(registry.ENV_VAR, EXAMPLE)
  with pytest.raises(ValueError, match="built-in"):
    representations.register("monet", lambda size, **kw: None)
  with pytest.raises(ValueError, match="built-in"):
    representations.register("vae", lambda size, **kw: None)   # an alias
  with pytest.raises(TypeError, match="not callable"):
    representations.register("edges", 3)
  with pytest.raises(ValueError, match="letters"):
    representations.register("my edges", lambda size, **kw: None)
  try:
    factory = _factory_for("renamed")
    representations.register("renamed", factory)
    assert representations.register("renamed", factory) is factory   # the same: no error
    with pytest.raises(ValueError, match="already registered"):
      representations.register("renamed", lambda size, **kw: None)
    assert representations.make("Renamed", "full", image_size=16).dim == 32   # names normalised
    with pytest.raises(ValueError, match="size='full'"):
      representations.make("renamed", "small", image_size=16)   # the factory ignores the size
    representations.register("wrong", _factory_for("other"))
    with pytest.raises(ValueError, match="name='other'"):
      representations.make("wrong", "full")
    representations.register("not_a_rep", lambda size, **kw: {"z": 1})
    with pytest.raises(TypeError, match="not a representations.Representation"):
      representations.make("not_a_rep", "full")
  finally:
    for name in ("renamed", "wrong", "not_a_rep", NAME):
      registry.remove(name)


def test_unknown_name_says_how_to_register(monkeypatch):
  monkeypatch.delenv(registry.ENV_VAR, raising=False)
  with pytest.raises(ValueError, match=registry.ENV_VAR):
    representations.canonical_name("no_such_model")
  monkeypatch.setenv(registry.ENV_VAR, "/nonexistent/plugin.py")
  with pytest.raises(ImportError, match="does not import"):
    registry.load_plugins(force=True)


def test_decorator_registers_in_process():
  try:
    base = _factory_for(NAME)

    @representations.register("decorated")
    def make_decorated(size, image_size=64, **overrides):
      return dataclasses.replace(base(size, image_size=image_size, **overrides),
                                 name="decorated", size=size)

    rep = representations.make("decorated", "medium", image_size=16)
    assert rep.dim == 16 and "decorated" in representations.names()
    assert not representations.selects_dims("decorated")
    images = np.random.RandomState(0).randint(0, 256, (3, 16, 16, 3)).astype(np.uint8)
    params = rep.init(jax.random.PRNGKey(0), images)
    z = rep.encode(params, images)
    assert z.shape == (3, 16) and z.dtype == jnp.float32
  finally:
    registry.remove("decorated")
    registry.remove(NAME)


def _run(script, *args):
  cmd = [sys.executable, os.path.join(REPO, "experiments", script), *args]
  out = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=300,
                       env=dict(os.environ, PYTHONPATH=REPO, **{registry.ENV_VAR: EXAMPLE}))
  assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
  return out.stdout


def test_binaries_train_evaluate_and_the_agent_embeds_a_registered_model(tmp_path, plugin_env):
  workdir = str(tmp_path / NAME)
  out = _run("train_representation.py", f"--model={NAME}", "--size=small", f"--workdir={workdir}",
             "--image_size=32", "--batch_size=16", "--log_every=1", "--figure_every=20",
             "--steps=20", "--learning_rate=0.01")
  assert "step 20" in out
  with open(os.path.join(workdir, "log.csv")) as f:
    losses = [float(r["loss"]) for r in csv.DictReader(f)]
  assert len(losses) == 20 and np.mean(losses[-3:]) < 0.8 * np.mean(losses[:3])
  assert os.path.exists(os.path.join(workdir, "figures", "step_00000020.png"))

  result_path = str(tmp_path / "eval.json")
  _run("evaluate_representation.py", f"--workdir={workdir}", "--num_frames=32",
       "--batch_size=16", f"--output={result_path}")
  with open(result_path) as f:
    result = json.load(f)
  assert result["model"] == NAME and result["size"] == "small"
  assert 0 < result["reconstruction_mse"] < 0.25   # sigmoid outputs against [0, 1] pixels

  # What train_agent.py --inputs / --aux_tasks=linear_autoencoder do with it.
  embed, rep = inputs_lib.load_representation(NAME, workdir, size=2)
  assert rep.dim == 2
  tiny = Config(policy_torso_size=8, policy_head_size=8, critic_torso_size=8, critic_head_size=8,
                num_envs=2, unroll_length=2, updates_per_iteration=1, iterations_per_chunk=1,
                batch_size=2, num_samples=2, replay_capacity=64, min_replay_steps=18,
                switch_every=4, inputs="embedding")
  env = PointMass(episode_length=8, image_size=32)
  tasks = inputs_lib.feature_control_tasks(env, embed, z_min=[-1.0, -1.0], z_max=[1.0, 1.0])
  trainer = train_lib.make_train(tiny, env, inputs_lib.make_inputs(tiny, env, embed, tasks))
  abstract = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
  assert abstract.replay.data["obs"]["embedding"].shape[-1] == 2
  assert abstract.replay.data["rewards"].shape[-1] == 5   # main task + min / max of 2 dims
