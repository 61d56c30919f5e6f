"""The jitted actor-learner loop (brax / purejaxrl style).

One iteration: N envs act K = unroll_length steps with the policy head of each env's scheduled
intention (sampled actions, behaviour log-probs stored), the steps go into the device replay, and
U = updates_per_iteration learner updates run on sequences sampled from it. A chunk is a
`lax.scan` over `iterations_per_chunk` iterations in one jitted call; the host checkpoints and
logs between chunks (no callbacks inside the jitted code).

    trainer = make_train(config, env)
    state = trainer.init(key)
    state, metrics = trainer.chunk(state)     # metrics leaves [iterations_per_chunk, ...]
    results = trainer.evaluate(state.learner.policy_params, state.learner.normalizer, key)
"""

import dataclasses
from typing import Any, Callable, Dict, Optional, Sequence, Tuple

import jax
import jax.numpy as jnp
from flax import struct

from repmatters.agents import learner as learner_lib
from repmatters.agents import normalizer as normalizer_lib
from repmatters.agents import replay as replay_lib
from repmatters.agents import schedulers
from repmatters.agents.config import Config
from repmatters.agents.inputs import AgentInputs, make_inputs
from repmatters.agents.networks import gaussian_log_prob
from repmatters.sim.wrappers import tree_select


@struct.dataclass
class EpisodeTracker:
  returns: jax.Array  # f32[N, K] returns of the running episodes, every task
  success_any: jax.Array  # f32[N] main-task success reached at some step


@struct.dataclass
class TrainState:
  learner: learner_lib.LearnerState
  replay: replay_lib.ReplayState
  env_state: Any  # batched sim State [N]
  agent_obs: Dict[str, jax.Array]  # [N, ...] agent observation of env_state
  scheduler: schedulers.SchedulerState
  episodes: EpisodeTracker
  key: jax.Array
  env_steps: jax.Array  # int32[]
  iterations: jax.Array  # int32[]




def env_episode_length(env, default: int) -> int:
  """The env's episode length: env.episode_length, env.config.episode_length, or `default`."""
  if hasattr(env, "episode_length"):
    return int(env.episode_length)
  env_config = getattr(env, "config", None)
  if env_config is not None and "episode_length" in env_config:
    return int(env_config["episode_length"])
  return default


def _sanitize(tree):
  return jax.tree.map(lambda x: jnp.nan_to_num(x) if jnp.issubdtype(x.dtype, jnp.floating) else x,
                      tree)


def _select_head(x: jax.Array, index: jax.Array) -> jax.Array:
  """x [N, K, A], index int[N] -> [N, A]."""
  return jnp.take_along_axis(x, index[:, None, None], axis=1)[:, 0]


@dataclasses.dataclass(frozen=True)
class Trainer:
  """The training program for one env; `init`, `chunk` and `evaluate` are jitted."""
  config: Config
  env: Any
  inputs: AgentInputs
  learner: learner_lib.Learner
  scheduler: schedulers.Scheduler
  init: Callable[[jax.Array], TrainState]
  chunk: Callable[[TrainState], Tuple[TrainState, Dict[str, jax.Array]]]
  evaluate: Callable[..., Dict[str, jax.Array]]
  init_fn: Optional[Callable[[jax.Array], TrainState]] = None  # un-jitted init
  chunk_fn: Optional[Callable[[TrainState], Tuple[TrainState, Dict[str, jax.Array]]]] = None
  # 0: the plain program. P > 0: a population of P members (population.py): every TrainState
  # leaf has a leading member axis [P, ...] except env_state, one flat batch of P x N worlds
  # (member k's envs are rows k * N .. (k + 1) * N - 1), so that physics steps all worlds in one
  # call, as MuJoCo Warp requires; metrics leaves are [P, iterations, ...].
  members: int = 0

  @property
  def task_names(self) -> Tuple[str, ...]:
    return self.inputs.task_names

  @property
  def steps_per_iteration(self) -> int:
    return self.config.num_envs * self.config.unroll_length

  @property
  def steps_per_chunk(self) -> int:
    return self.steps_per_iteration * self.config.iterations_per_chunk


def commit(tree: Any) -> Any:
  """`tree` committed to the default device. Every state that enters `chunk` is (the fresh one,
  restored checkpoints, warm starts, stacked populations), so that `chunk` compiles once: an
  uncommitted input (arrays made on the host) compiles a program of its own, and its committed
  output then a second one (19-22 s on the H100 and H200, sessions 41-46)."""
  return jax.device_put(tree, jax.devices()[0])


def make_train(config: Config, env, inputs: Optional[AgentInputs] = None,
               mesh: Optional[jax.sharding.Mesh] = None, members: int = 0) -> Trainer:
  """Builds the jitted training program of `config` on a single (unbatched) env.

  With a `mesh` of several devices (axis 'batch', see sharding.py) each device samples its share
  of the learner batch from its own envs' replay and the batch is constrained to be sharded
  along 'batch'; without one (or with one device) nothing changes.

  members=P > 0 builds a population of P independent runs in one program (population.py; see
  Trainer.members): `init` takes keys [P, 2], and member k is the run the plain program makes
  from key k. The learner, replay and scheduler are vmapped over members; the envs of all
  members step as one flat batch.
  """
  if members < 0:
    raise ValueError("members must be >= 0, got %d" % members)
  config.validate()
  if members and mesh is not None and mesh.size > 1:
    raise ValueError("a population runs on one device")
  episode_length = env_episode_length(env, config.episode_length)
  config = config.replace(episode_length=episode_length)
  inputs = inputs if inputs is not None else make_inputs(config, env)
  num_tasks = len(inputs.task_names)
  action_size = int(env.action_size)
  num_envs = config.num_envs
  learner = learner_lib.make_learner(config, num_tasks, action_size)
  scheduler = schedulers.make_scheduler(config, num_tasks, inputs.main_task, episode_length)
  # A representation embeds at most encode_batch_size worlds at once. Not across a mesh: the
  # batches' scan would run over the sharded world axis (each step on one device's worlds).
  encode_batch = config.encode_batch_size if mesh is None or mesh.size == 1 else 0
  observe = inputs.observe_worlds(encode_batch)  # [W] obs -> [W] stored obs
  task_rewards = inputs.task_rewards_worlds(encode_batch)  # [W] states -> [W, K]
  embed_worlds = inputs.embed_worlds(encode_batch)  # [W] obs -> ([W, D], [W, D] | None); or None
  env_reset = jax.vmap(env.reset)
  env_step_fn = jax.vmap(env.step)
  sequence_steps = config.sequence_length + 1
  min_slots = max(sequence_steps, -(-config.min_replay_steps // num_envs))

  per_member = jax.vmap if members else (lambda f: f)
  num_worlds = num_envs * max(members, 1)

  def world_keys(key):
    """Reset keys of one member's N envs (keys [P, 2] -> [P * N, 2] for a population)."""
    if not members:
      return jax.random.split(key, num_envs)
    return jax.vmap(lambda k: jax.random.split(k, num_envs))(key).reshape(num_worlds, -1)

  def by_member(x):
    """[P * N, ...] -> [P, N, ...] (a population's world leaves; identity for the plain one)."""
    return x.reshape((members, num_envs) + x.shape[1:]) if members else x

  def by_world(x):
    return x.reshape((num_worlds,) + x.shape[2:]) if members else x

  def env_step(env_state, action, key):
    """Steps all envs (action [(P,) N, A]); finished ones restart. Returns (stepped, next)."""
    stepped = env_step_fn(env_state, by_world(action))
    done = (stepped.done > 0.5) | jnp.isnan(stepped.done)

    def restart(s):
      fresh = env_reset(world_keys(key))
      return tree_select(done, fresh, s)

    return stepped, jax.lax.cond(jnp.any(done), restart, lambda s: s, stepped)

  def observe_members(obs):
    return jax.tree.map(by_member, _sanitize(observe(obs)))

  def init_member(learner_key, sched_key, key, agent_obs):
    example_obs = inputs.network_obs(jax.tree.map(lambda x: x[0], agent_obs))
    learner_state = learner.init(learner_key, example_obs)
    example_step = {
        "obs": agent_obs,
        "action": jnp.zeros((num_envs, action_size), jnp.float32),
        "log_prob": jnp.zeros((num_envs,), jnp.float32),
        "rewards": jnp.zeros((num_envs, num_tasks), jnp.float32),
        "done": jnp.zeros((num_envs,), jnp.float32),
    }
    return dict(
        learner=learner_state,
        replay=replay_lib.init(example_step, config.replay_capacity, num_envs),
        agent_obs=agent_obs,
        scheduler=scheduler.init(sched_key, num_envs),
        episodes=EpisodeTracker(returns=jnp.zeros((num_envs, num_tasks), jnp.float32),
                                success_any=jnp.zeros((num_envs,), jnp.float32)),
        key=key,
        env_steps=jnp.int32(0),
        iterations=jnp.int32(0))

  def init(key: jax.Array) -> TrainState:
    """key [2] (a population: keys [P, 2], one per member)."""
    env_key, learner_key, sched_key, key = per_member(lambda k: tuple(jax.random.split(k, 4)))(key)
    env_state = env_reset(world_keys(env_key))
    agent_obs = observe_members(env_state.obs)
    parts = per_member(init_member)(learner_key, sched_key, key, agent_obs)
    return TrainState(env_state=env_state, **parts)

  def act_member(params, norm, agent_obs, intention, key):
    action_key, reset_key, sched_key = jax.random.split(key, 3)
    mean, std = learner.policy_apply(params, norm, inputs.network_obs(agent_obs, 1))  # [N, K, A]
    mean = _select_head(mean, intention)  # [N, A]
    std = _select_head(std, intention)
    action = mean + std * jax.random.normal(action_key, mean.shape)
    log_prob = gaussian_log_prob(mean, std, action)  # [N]
    return action, log_prob, reset_key, sched_key

  def record_member(sched, tracker, sched_key, agent_obs, action, log_prob, rewards, done,
                    success):
    """One member's scheduler step, episode statistics and transition after an env step."""
    next_sched = scheduler.update(sched, sched_key, rewards, done)
    ended = done > 0.5
    returns = tracker.returns + rewards
    success_any = jnp.maximum(tracker.success_any, success)
    ended_f = ended.astype(jnp.float32)
    pinned_f = ended_f * scheduler.pinned(num_envs).astype(jnp.float32)  # main task all along
    episode_stats = {
        "episodes": jnp.sum(ended_f),
        "return_sum": jnp.sum(ended_f[:, None] * returns, axis=0),  # [K]
        "success_sum": jnp.sum(ended_f * success),
        "success_any_sum": jnp.sum(ended_f * success_any),
        "pinned_episodes": jnp.sum(pinned_f),
        "pinned_success_sum": jnp.sum(pinned_f * success),
        "pinned_success_any_sum": jnp.sum(pinned_f * success_any),
    }
    tracker = EpisodeTracker(returns=jnp.where(ended[:, None], 0.0, returns),
                             success_any=jnp.where(ended, 0.0, success_any))
    transition = {"obs": agent_obs, "action": action, "log_prob": log_prob, "rewards": rewards,
                  "done": done}
    return next_sched, tracker, transition, episode_stats, jnp.mean(rewards, axis=0)

  def act_step(carry, key):
    params, norm, env_state, agent_obs, sched, tracker = carry
    action, log_prob, reset_key, sched_key = per_member(act_member)(
        params, norm, agent_obs, sched.intention, key)
    stepped, next_state = env_step(env_state, jnp.clip(action, -1.0, 1.0), reset_key)
    rewards = by_member(jnp.nan_to_num(task_rewards(stepped).astype(jnp.float32)))  # [N, K]
    done = by_member(jnp.where(jnp.isnan(stepped.done), 1.0, stepped.done).astype(jnp.float32))
    success = by_member(jnp.nan_to_num(stepped.info["success"].astype(jnp.float32)))
    next_sched, tracker, transition, episode_stats, mean_rewards = per_member(record_member)(
        sched, tracker, sched_key, agent_obs, action, log_prob, rewards, done, success)
    next_obs = observe_members(next_state.obs)
    carry = (params, norm, next_state, next_obs, next_sched, tracker)
    return carry, (transition, episode_stats, mean_rewards)

  def learn(learner_state, replay, key):
    """U updates if the replay is warm, else none (same output structure)."""

    def one_update(state, k):
      sample_key, update_key = jax.random.split(k)
      if mesh is not None and mesh.size > 1:
        batch = replay_lib.sample_sequences_per_shard(replay, sample_key, config.batch_size,
                                                      sequence_steps, mesh.size)
        batch = jax.lax.with_sharding_constraint(
            batch, jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("batch")))
      else:
        batch = replay_lib.sample_sequences(replay, sample_key, config.batch_size,
                                            sequence_steps)
      batch = dict(batch, obs=inputs.network_obs(batch["obs"], 2))  # [B, L+1, ...]
      return learner.update(state, batch, update_key)

    def run(state):
      state, stats = jax.lax.scan(one_update, state,
                                  jax.random.split(key, config.updates_per_iteration))
      return state, jax.tree.map(lambda x: jnp.mean(x, axis=0), stats)

    stats_shape = jax.eval_shape(run, learner_state)[1]

    def skip(state):
      return state, jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), stats_shape)

    ready = replay.size >= min_slots
    state, stats = jax.lax.cond(ready, run, skip, learner_state)
    stats["learner_active"] = ready.astype(jnp.float32)
    return state, stats

  def learn_member(learner_state, replay, transitions, ep_stats, mean_rewards, sched,
                   env_steps, key):
    """One member's replay insert, learner updates and metrics after its unroll."""
    norm = learner_state.normalizer
    if config.normalize_observations:
      norm = normalizer_lib.update(norm, transitions["obs"])
    replay = replay_lib.insert(replay, transitions)
    learner_state, learner_stats = learn(learner_state.replace(normalizer=norm), replay, key)
    metrics = jax.tree.map(lambda x: jnp.sum(x, axis=0), ep_stats)
    metrics["step_reward"] = jnp.mean(mean_rewards, axis=0)  # [K]
    metrics.update(learner_stats)
    metrics.update(scheduler.metrics(sched))
    env_steps = env_steps + config.unroll_length * num_envs
    metrics["env_steps"] = env_steps
    metrics["num_updates"] = learner_state.num_updates
    metrics["replay_steps"] = replay.size * num_envs
    return learner_state, replay, env_steps, metrics

  # A population's scans run over time with members inside ([T, P, ...]: the unroll's keys and
  # outputs, a chunk's metrics); its members hold [P, T, ...]. The plain program has no P.
  swap_leading = (lambda x: jnp.swapaxes(x, 0, 1)) if members else (lambda x: x)

  def iteration(state: TrainState, _):
    key, act_key, learn_key = per_member(lambda k: tuple(jax.random.split(k, 3)))(state.key)
    ls = state.learner
    carry = (ls.policy_params, ls.normalizer, state.env_state, state.agent_obs, state.scheduler,
             state.episodes)
    unroll_keys = per_member(lambda k: jax.random.split(k, config.unroll_length))(act_key)
    carry, (transitions, ep_stats, mean_rewards) = jax.lax.scan(
        act_step, carry, swap_leading(unroll_keys))
    _, _, env_state, agent_obs, sched, tracker = carry
    transitions, ep_stats, mean_rewards = jax.tree.map(swap_leading,
                                                       (transitions, ep_stats, mean_rewards))
    learner_state, replay, env_steps, metrics = per_member(learn_member)(
        ls, state.replay, transitions, ep_stats, mean_rewards, sched, state.env_steps, learn_key)
    new_state = TrainState(learner=learner_state, replay=replay, env_state=env_state,
                           agent_obs=agent_obs, scheduler=sched, episodes=tracker, key=key,
                           env_steps=env_steps, iterations=state.iterations + 1)
    return new_state, metrics

  def chunk(state: TrainState):
    state, metrics = jax.lax.scan(iteration, state, None, length=config.iterations_per_chunk)
    return state, jax.tree.map(swap_leading, metrics)  # population: [P, iterations, ...]

  def evaluate(policy_params: Any, normalizer: normalizer_lib.NormalizerState, key: jax.Array,
               num_envs_per_task: int = config.eval_envs,
               tasks: Optional[Sequence[int]] = None, record_frames: bool = False,
               sample_actions: bool = False, q_table: Optional[jax.Array] = None,
               trace_envs: int = 0, unscheduled_too: bool = False):
    """Greedy (mean action) episodes of each listed task's policy, `num_envs_per_task` each
    (with sample_actions, actions drawn from the policy as when acting in training).

    With a scheduler `q_table` f32[J, H, P, K] (SAC-Q's learned table, from a checkpoint) the
    episodes are scheduled instead, as SAC-Q acts: at each segment boundary every env runs the
    intention with the highest value in the main task's table given the intentions run so far
    (the main task where that row was never visited); `tasks` must then be the main task alone,
    and the result adds 'intentions' int32[E, H], the sequence each env ran. With
    `unscheduled_too` as well, a second row of `num_envs_per_task` envs runs the main task's
    policy alone in the same batch (one pass over the episode for both; the results' task axis
    is then [scheduled, main policy alone], and the first row equals the scheduled evaluation
    alone with the same key).

    Returns per listed task t: 'returns' [T, K] mean episode return of every task under policy t,
    'success' [T] main-task success at the episode's last step, 'success_any' [T] at any step,
    'success_by_step' [T, episode_length] the fraction of envs with main-task success at each
    step (an ended episode keeps its last value),
    'success_tail' [T] the fraction of the last 10% of steps with main-task success,
    'final_main_reward' [T] the main-task reward at the last step (a policy that hovers at a
    saturating reward's threshold shows a final reward near 1 with a low 'success');
    with record_frames, 'frames' [E, C, H, W, 3] of the first env of the first listed task;
    with trace_envs = n > 0 (envs with privileged state, the Sawyer cell), 'trace' of the first
    n envs of each listed task (task-major: L listed tasks -> L n columns) at every step:
    'tcp_z', 'green_z' [T, L n] (m), 'grasp', 'finger_ticks' [T, L n], 'action' [T, L n, A],
    'intention' [T, L n] (the task whose policy acted), 'rewards' [T, L n, K] and, for tasks
    generated from a representation, its embedding 'z' [T, L n, D] (before the rewards' clip).
    """
    scheduled = q_table is not None
    if unscheduled_too and not scheduled:
      raise ValueError("unscheduled_too adds unscheduled episodes to a scheduled evaluation: "
                       "pass q_table")
    listed = tuple(range(num_tasks)) if tasks is None else tuple(tasks)
    task_ids = jnp.asarray(listed * (2 if unscheduled_too else 1), jnp.int32)
    num_listed = task_ids.shape[0]
    total = num_listed * num_envs_per_task
    intention = jnp.repeat(task_ids, num_envs_per_task)  # [E]
    follows_table = jnp.arange(total) < (num_envs_per_task if unscheduled_too else total)  # [E]
    if trace_envs and not hasattr(env, "privileged"):
      raise ValueError("trace_envs needs an env with privileged state (the Sawyer cell)")
    if not 0 <= trace_envs <= num_envs_per_task:
      raise ValueError("trace_envs=%d must lie in [0, num_envs_per_task=%d]"
                       % (trace_envs, num_envs_per_task))
    traced = (jnp.arange(num_listed)[:, None] * num_envs_per_task
              + jnp.arange(trace_envs)[None, :]).reshape(-1)  # [L n] env indices
    if scheduled and tuple(tasks or ()) != (inputs.main_task,):
      raise ValueError("a scheduled evaluation lists the main task alone, got tasks=%r" % (tasks,))
    history = jnp.full((total, scheduler.num_segments), -1, jnp.int32)  # [E, H]
    env_state = env_reset(jax.random.split(key, total))
    # With JAX's default PRNG split(key, n)[i] equals fold_in(key, i): the action noise takes
    # child `total`, which no env's reset key is (fold_in(key, t) was reset key t).
    noise_key = jax.random.fold_in(key, total)
    params, norm = policy_params, normalizer

    main = inputs.main_task
    tail_start = episode_length - max(1, episode_length // 10)

    def step(carry, t):
      (env_state, alive, returns, success, success_any, tail, final_reward, intention,
       history) = carry
      if scheduled:
        next_intention, next_history = greedy_schedule(q_table, t, intention, history)
        intention = jnp.where(follows_table, next_intention, intention)
        history = jnp.where(follows_table[:, None], next_history, history)
      agent_obs = inputs.network_obs(_sanitize(observe(env_state.obs)), 1)
      mean, std = learner.policy_apply(params, norm, agent_obs)
      action = _select_head(mean, intention)
      if sample_actions:
        noise = jax.random.normal(jax.random.fold_in(noise_key, t), action.shape)
        action = action + _select_head(std, intention) * noise
      action = jnp.clip(action, -1.0, 1.0)
      stepped = env_step_fn(env_state, action)
      z = None
      if trace_envs and embed_worlds is not None:  # the rewards from the traced embedding
        reading = embed_worlds(stepped.obs)  # ([E, D], [E, D] | None)
        rewards = jax.vmap(inputs.tasks.from_embedding)(reading, stepped)
        z = reading[0]
      else:
        rewards = task_rewards(stepped)
      rewards = jnp.nan_to_num(rewards.astype(jnp.float32))  # [E, K]
      s = jnp.nan_to_num(stepped.info["success"].astype(jnp.float32))
      done = (stepped.done > 0.5) | jnp.isnan(stepped.done)
      returns = returns + alive[:, None] * rewards
      success = jnp.where(alive > 0, s, success)
      success_any = jnp.maximum(success_any, alive * s)
      tail = tail + jnp.where(t >= tail_start, alive * s, 0.0)
      final_reward = jnp.where(alive > 0, rewards[:, main], final_reward)
      alive = alive * (1.0 - done.astype(jnp.float32))
      frame = None
      if record_frames:  # (a pixel agent's env observes its qpos: the decoder's images)
        frame = (env_state.obs if "images" in env_state.obs else agent_obs)["images"][0]
      trace = None
      if trace_envs:
        first = jax.tree.map(lambda x: x[traced], stepped)
        facts = jax.vmap(env.privileged)(first)
        trace = {"tcp_z": facts["tcp"][:, 2], "green_z": facts["cube_pos"][:, 0, 2],
                 "grasp": facts["grasp"], "finger_ticks": facts["finger_ticks"],
                 "tcp_x": facts["tcp"][:, 0], "tcp_y": facts["tcp"][:, 1],
                 "green_x": facts["cube_pos"][:, 0, 0], "green_y": facts["cube_pos"][:, 0, 1],
                 "yellow_x": facts["cube_pos"][:, 1, 0], "yellow_y": facts["cube_pos"][:, 1, 1],
                 "yellow_z": facts["cube_pos"][:, 1, 2],
                 "action": action[traced], "intention": intention[traced],
                 "rewards": rewards[traced]}
        if z is not None:
          trace["z"] = z[traced]
      return (stepped, alive, returns, success, success_any, tail, final_reward, intention,
              history), (frame, success, trace)

    zeros = jnp.zeros((total,))
    carry = (env_state, jnp.ones((total,)), jnp.zeros((total, num_tasks)), zeros, zeros, zeros,
             zeros, intention, history)
    (_, _, returns, success, success_any, tail, final_reward, _, history), (frames, by_step,
                                                                             trace) = (
        jax.lax.scan(step, carry, jnp.arange(episode_length)))
    per_task = lambda x: jnp.mean(x.reshape((num_listed, num_envs_per_task) + x.shape[1:]), 1)
    out = {"tasks": task_ids, "returns": per_task(returns), "success": per_task(success),
           "success_any": per_task(success_any),
           "success_tail": per_task(tail / (episode_length - tail_start)),
           "final_main_reward": per_task(final_reward),
           "success_by_step": per_task(by_step.T)}  # [T, E] -> [tasks, T]
    if record_frames:
      out["frames"] = frames
    if trace_envs:
      out["trace"] = trace
    if scheduled:
      out["intentions"] = history
    return out

  def greedy_schedule(q_table, t, intention, history):
    """At segment boundaries, the best next intention of the main task's table per env."""
    segment = jnp.minimum(t // scheduler.switch_every, scheduler.num_segments - 1)
    boundary = (t % scheduler.switch_every == 0) & (t // scheduler.switch_every <
                                                     scheduler.num_segments)
    segments = jnp.full(intention.shape, segment, jnp.int32)
    code = scheduler.prefix_code(history, segments)  # [E]
    table = inputs.main_task if q_table.shape[0] > 1 else 0
    values = q_table[table, segment, code]  # [E, K]
    best = jnp.where(jnp.any(values != 0, axis=-1), jnp.argmax(values, axis=-1),
                     inputs.main_task).astype(jnp.int32)
    history = jnp.where(boundary, history.at[:, segment].set(best), history)
    return jnp.where(boundary, best, intention), history

  jit_init = jax.jit(init)

  def committed_init(key):
    if members and key.shape[0] != members:
      raise ValueError("population of %d members got %d keys" % (members, key.shape[0]))
    return commit(jit_init(key))

  static = ("num_envs_per_task", "tasks", "record_frames", "sample_actions", "trace_envs",
            "unscheduled_too")
  jit_evaluate = jax.jit(evaluate, static_argnames=static)

  def evaluate_members(policy_params: Any, normalizer: Any, keys: jax.Array,
                       num_envs_per_task: int = config.eval_envs,
                       tasks: Optional[Sequence[int]] = None, record_frames: bool = False,
                       sample_actions: bool = False, q_table: Optional[jax.Array] = None,
                       unscheduled_too: bool = False):
    """`evaluate` of each member in turn (its params, normalizer, key and q_table [P, ...]);
    results [P, ...]. Member after member, since each evaluation steps its own envs."""
    results = []
    for k in range(members):
      pick = lambda tree: jax.tree.map(lambda x: x[k], tree)
      results.append(jit_evaluate(
          pick(policy_params), pick(normalizer), keys[k], num_envs_per_task=num_envs_per_task,
          tasks=tasks, record_frames=record_frames, sample_actions=sample_actions,
          q_table=None if q_table is None else q_table[k], unscheduled_too=unscheduled_too))
    return jax.tree.map(lambda *xs: jnp.stack(xs), *results)

  return Trainer(
      config=config, env=env, inputs=inputs, learner=learner, scheduler=scheduler,
      init=committed_init, chunk=jax.jit(chunk, donate_argnums=0),
      evaluate=evaluate_members if members else jit_evaluate,
      init_fn=init, chunk_fn=chunk, members=members)


def summarize_chunk(metrics: Dict[str, Any], task_names: Sequence[str]) -> Dict[str, float]:
  """Host-side: chunk metrics (leaves [I, ...]) -> flat dict of floats for logging."""
  import numpy as np  # pylint: disable=g-import-not-at-top
  m = jax.tree.map(np.asarray, metrics)
  out = {"env_steps": float(m["env_steps"][-1]), "num_updates": float(m["num_updates"][-1]),
         "replay_steps": float(m["replay_steps"][-1])}
  episodes = float(np.sum(m["episodes"]))
  out["episodes"] = episodes
  if episodes > 0:
    returns = np.sum(m["return_sum"], axis=0) / episodes
    for name, value in zip(task_names, returns):
      out["return/%s" % name] = float(value)
    out["success"] = float(np.sum(m["success_sum"]) / episodes)
    out["success_any"] = float(np.sum(m["success_any_sum"]) / episodes)
  pinned = float(np.sum(m["pinned_episodes"]))
  if pinned > 0:  # episodes of envs pinned to the main task (config.main_task_fraction)
    out["pinned_episodes"] = pinned
    out["pinned_success"] = float(np.sum(m["pinned_success_sum"]) / pinned)
    out["pinned_success_any"] = float(np.sum(m["pinned_success_any_sum"]) / pinned)
  active = m["learner_active"] > 0
  per_task_keys = ("critic_loss", "q_mean", "target_mean", "policy_loss_mean",
                   "policy_loss_stddev", "temperature", "kl_mean", "kl_stddev", "alpha_mean",
                   "alpha_stddev", "ess_fraction", "policy_std")
  scalar_keys = ("critic_loss_total", "policy_loss_total", "valid_fraction", "critic_grad_norm",
                 "policy_grad_norm")
  if np.any(active):
    for key in per_task_keys:
      values = np.mean(m[key][active], axis=0)
      for name, value in zip(task_names, values):
        out["learner/%s/%s" % (key, name)] = float(value)
    for key in scalar_keys:
      out["learner/%s" % key] = float(np.mean(m[key][active]))
  for name, value in zip(task_names, m["step_reward"][-1]):
    out["step_reward/%s" % name] = float(value)
  for name, value in zip(task_names, np.mean(m["intention_fraction"], axis=0)):
    out["scheduler/intention/%s" % name] = float(value)
  out["scheduler/main_reward_seen"] = float(m["main_reward_seen"][-1])
  out["scheduler/stand_in_uniform_fraction"] = float(np.mean(m["stand_in_uniform_fraction"]))
  return out


def train(trainer: Trainer, key: jax.Array, total_env_steps: int,
          on_chunk: Optional[Callable[[TrainState, Dict[str, float]], None]] = None,
          state: Optional[TrainState] = None) -> TrainState:
  """Host loop: init (or continue from `state`) and run chunks until total_env_steps."""
  state = trainer.init(key) if state is None else state
  while int(state.env_steps) < total_env_steps:
    state, metrics = trainer.chunk(state)
    if on_chunk is not None:
      on_chunk(state, summarize_chunk(metrics, trainer.task_names))
  return state
