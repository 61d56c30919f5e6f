"""Do the carried study warm starts apply to trainers built from their specs by today's code?"""
import dataclasses, glob, os
os.environ["XLA_FLAGS"] = "--xla_cpu_use_fusion_emitters=false"
import jax
from repmatters.agents import experiment, train as train_lib, warm_start
reps = {"monet": "docs/representations/rep_monet", "transporter": "docs/representations/rep_transporter",
        "beta_vae_entangled": "docs/representations/rep_beta_vae_entangled_sizesmall"}
for d in sorted(glob.glob("docs/studies/*/*/seed_*")):
  spec = experiment.read_spec(d)
  if spec.representation_dir:
    spec = dataclasses.replace(spec, representation_dir=reps[spec.inputs])
  try:
    config, env, inputs = experiment.build(spec)
    tr = train_lib.make_train(config, env, inputs)
    abstract = jax.eval_shape(tr.init, jax.random.PRNGKey(0))
    _, meta = warm_start.apply(abstract, d + "/warm_start.npz")
    print("OK  ", d, meta["env_steps"], flush=True)
  except Exception as e:
    print("FAIL", d, type(e).__name__, str(e)[:300], flush=True)
