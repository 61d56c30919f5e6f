"""Multi-task MPO with Retrace and SAC-X scheduling: networks, losses, replay, training loop.

    from repmatters.agents import Config, make_train
    trainer = make_train(Config(num_envs=1024), env)
    state = trainer.init(jax.random.PRNGKey(0))
    state, metrics = trainer.chunk(state)
"""

from repmatters.agents.config import Config
from repmatters.agents.schedulers import Scheduler, make_scheduler
from repmatters.agents.train import TrainState, Trainer, make_train, summarize_chunk

__all__ = ["Config", "Scheduler", "TrainState", "Trainer", "make_scheduler", "make_train",
           "summarize_chunk"]
