"""The learner learns: greedy returns on the point-mass env rise within a few hundred updates."""

import jax
import numpy as np

from repmatters.agents import train as train_lib
from repmatters.agents.config import Config
from repmatters.agents.point_mass import PointMass

# Small networks and a faster pace (larger KL bound, frequent target refresh, lr 1e-3) so
# learning shows within ~800 updates on a CPU.
CONFIG = Config(policy_torso_size=64, policy_head_size=64, critic_torso_size=64,
                critic_head_size=64, num_envs=16, unroll_length=8, updates_per_iteration=8,
                iterations_per_chunk=25, batch_size=16, num_samples=10, replay_capacity=20_000,
                min_replay_steps=640, switch_every=10, target_update_period=25, eval_envs=32,
                epsilon_mean=1e-2, discount=0.95, learning_rate=1e-3, scheduler="uniform")


def test_point_mass_returns_increase():
  trainer = train_lib.make_train(CONFIG, PointMass(episode_length=40))
  state = trainer.init(jax.random.PRNGKey(0))
  evaluate = lambda s: np.diag(np.asarray(trainer.evaluate(
      s.learner.policy_params, s.learner.normalizer, jax.random.PRNGKey(7))["returns"]))
  before = evaluate(state)  # return of each task under its own greedy policy
  summaries = []
  state = train_lib.train(trainer, None, total_env_steps=4 * trainer.steps_per_chunk,
                          on_chunk=lambda s, summary: summaries.append(summary), state=state)
  after = evaluate(state)
  assert int(state.learner.num_updates) > 700
  assert [s["env_steps"] for s in summaries] == [(i + 1) * trainer.steps_per_chunk
                                                 for i in range(4)]
  assert all(np.isfinite(s["learner/critic_loss_total"]) for s in summaries[1:])
  near, right = trainer.task_names.index("near"), trainer.task_names.index("right")
  # 'near' (go to the random target) and 'right' (go to x = 1): 40-step returns.
  assert after[near] > before[near] + 4.0, (before, after)
  assert after[right] > before[right] + 5.0, (before, after)
  # The KL constraints held: the mean KL stays within a small multiple of its bound.
  for name in trainer.task_names:
    assert summaries[-1]["learner/kl_mean/%s" % name] < 5 * CONFIG.epsilon_mean
