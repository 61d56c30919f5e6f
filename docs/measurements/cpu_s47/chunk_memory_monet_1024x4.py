"""Temp memory of the lift chunk's compiled program, MONet (small) inputs at 1,024 x 4, with the
encoder over all worlds at once (encode_batch_size=0) and in batches of 256 (the default)."""
import os, sys, time
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
import jax
from repmatters.agents import experiment, train as train_lib

for batch in sys.argv[1:]:
  t0 = time.time()
  spec = experiment.Spec(task="lift", inputs="monet", representation_size=2,
                         representation_dir="docs/representations/rep_monet", num_envs=1024,
                         physics="jax", overrides=["unroll_length=4", "iterations_per_chunk=1",
                                                   "encode_batch_size=%s" % batch])
  config, env, inputs = experiment.build(spec)
  trainer = train_lib.make_train(config, env, inputs)
  state = jax.eval_shape(trainer.init, jax.random.PRNGKey(0))
  stats = jax.jit(trainer.chunk).lower(state).compile().memory_analysis()
  print("encode_batch_size=%s: temp %.2f GiB, arguments %.2f GiB (%.0f s)" % (
      batch, stats.temp_size_in_bytes / 2**30, stats.argument_size_in_bytes / 2**30,
      time.time() - t0), flush=True)
