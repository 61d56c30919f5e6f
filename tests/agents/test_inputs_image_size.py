"""The agent's frozen representation: a checkpoint trained at another image size than the env
renders is a ValueError naming both sizes and --image_size (not a flax shape error); a mistyped
--representation_dir creates nothing."""

import jax
import pytest

from repmatters.agents import experiment
from repmatters.agents import inputs as inputs_lib
from tests.representations.test_load_checks import checkpoint16  # noqa: F401 (a fixture)


def _observe(spec):
  _, env, agent_inputs = experiment.build(spec)
  obs = jax.eval_shape(env.reset, jax.random.PRNGKey(0)).obs
  return jax.eval_shape(agent_inputs.observe, obs)


def test_embedding_of_another_image_size_names_both_sizes_and_the_flag(checkpoint16):
  spec = experiment.Spec(task="point_mass", inputs="beta_vae_entangled",
                         representation_dir=checkpoint16, image_size=32)
  # experiment.build passes the spec's image size, so the load itself refuses.
  with pytest.raises(ValueError, match="trained on 16 px images, not the requested 32 px: "
                                       "pass --image_size=16"):
    _observe(spec)
  out = _observe(experiment.Spec(task="point_mass", inputs="beta_vae_entangled",
                                 representation_dir=checkpoint16, image_size=16))
  assert out["embedding"].ndim == 1
  # Loaded without a size, the embedding refuses images of another size when traced.
  embed, _ = inputs_lib.load_representation("beta_vae_entangled", checkpoint16)
  images = jax.ShapeDtypeStruct((1, 32, 32, 3), jax.numpy.uint8)
  with pytest.raises(ValueError, match="takes 16 px images, but the env renders 32x32 px: "
                                       "pass --image_size=16"):
    jax.eval_shape(embed, {"images": images})


def test_mistyped_representation_dir_creates_nothing(tmp_path):
  typo = tmp_path / "typo"
  spec = experiment.Spec(task="point_mass", inputs="beta_vae_entangled",
                         representation_dir=str(typo))
  with pytest.raises(FileNotFoundError, match="no checkpoint under %s" % typo):
    experiment.build(spec)
  assert not typo.exists()
