"""The device ring buffer: wrap-around, chronological sequences of one env, and the normaliser."""

import jax
import jax.numpy as jnp
import numpy as np

from repmatters.agents import normalizer
from repmatters.agents import replay


def _steps(start, num_steps, num_envs):
  """Leaves [U, N]: a global time counter and the env id."""
  t = jnp.arange(start, start + num_steps)[:, None] * jnp.ones((1, num_envs), jnp.int32)
  env = jnp.ones((num_steps, 1), jnp.int32) * jnp.arange(num_envs)[None]
  return {"t": t, "env": env, "obs": {"x": t.astype(jnp.float32)[..., None] * jnp.ones(2)}}


def test_insert_wraps_and_tracks_size():
  state = replay.init(jax.tree.map(lambda x: x[0], _steps(0, 1, 3)), capacity=30, num_envs=3)
  assert state.num_slots == 10 and int(state.size) == 0
  state = replay.insert(state, _steps(0, 4, 3))
  assert int(state.size) == 4 and int(state.insert_index) == 4
  state = replay.insert(state, _steps(4, 8, 3))  # 12 steps into 10 slots
  assert int(state.size) == 10 and int(state.insert_index) == 2
  np.testing.assert_array_equal(state.data["t"][:, 0], [10, 11, 2, 3, 4, 5, 6, 7, 8, 9])
  assert state.data["obs"]["x"].shape == (10, 3, 2)


def test_sequences_are_consecutive_steps_of_one_env_and_never_cross_the_write_head():
  state = replay.init(jax.tree.map(lambda x: x[0], _steps(0, 1, 4)), capacity=48, num_envs=4)
  sample = jax.jit(replay.sample_sequences, static_argnums=(2, 3))
  for start, count in ((0, 5), (5, 20)):  # partly filled, then wrapped (12 slots)
    state = replay.insert(state, _steps(start, count, 4))
    batch = sample(state, jax.random.PRNGKey(start), 256, 5)
    t, env = np.asarray(batch["t"]), np.asarray(batch["env"])
    assert t.shape == (256, 5)
    np.testing.assert_array_equal(np.diff(t, axis=1), 1)  # chronological, no wrap to old data
    assert np.all(env == env[:, :1])
    newest = start + count - 1
    oldest = max(0, newest - int(state.size) + 1)
    assert t.min() >= oldest and t.max() <= newest
    # Every valid start shows up.
    assert set(np.unique(t[:, 0])) == set(range(oldest, newest - 5 + 2))
    assert set(np.unique(env[:, 0])) == {0, 1, 2, 3}
  assert not bool(replay.can_sample(replay.init({"t": jnp.zeros(2)}, 10, 2), 2))


def test_normalizer_merges_batches_exactly():
  x = jax.random.normal(jax.random.PRNGKey(0), (3, 50, 4)) * jnp.array([1.0, 10.0, 0.1, 0.0]) + 3
  state = normalizer.init({"v": x[0, 0], "img": jnp.zeros((2, 2, 3), jnp.uint8)})
  assert set(state.mean) == {"v"}
  for i in range(3):
    state = normalizer.update(state, {"v": x[i]})
  flat = x.reshape(-1, 4)
  np.testing.assert_allclose(state.mean["v"], flat.mean(0), rtol=1e-5, atol=1e-5)
  np.testing.assert_allclose(state.var["v"], flat.var(0), rtol=1e-4, atol=1e-5)
  out = normalizer.normalize(state, {"v": flat, "img": jnp.ones((2, 2, 3), jnp.uint8)})
  np.testing.assert_allclose(out["v"][:, :3].mean(0), 0.0, atol=1e-4)
  np.testing.assert_allclose(out["v"][:, :3].std(0), 1.0, rtol=1e-3)
  np.testing.assert_allclose(out["v"][:, 3], 0.0)  # constant feature stays finite
  assert out["img"].dtype == jnp.uint8
