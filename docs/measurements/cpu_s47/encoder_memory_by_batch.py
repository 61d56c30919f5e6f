"""Compiled temp memory of each trained encoder on 256 and 1,024 frames (64 px): all at once
(vmap) against batches of 256 (inputs.map_worlds, as Config.encode_batch_size does)."""
import os, sys
os.environ.setdefault("XLA_FLAGS", "--xla_cpu_use_fusion_emitters=false")
import jax, jax.numpy as jnp
from repmatters.agents import inputs
from repmatters.agents.inputs import map_worlds
for name, d in [("monet", "docs/representations/rep_monet"), ("transporter", "docs/representations/rep_transporter"),
                ("beta_vae_entangled", "docs/representations/rep_beta_vae_entangled_sizesmall")]:
  embed, rep = inputs.load_representation(name, d, size=2 if name != "beta_vae_entangled" else "small")
  for n in (256, 1024):
    obs = {"images": jax.ShapeDtypeStruct((n, 1, 64, 64, 3), jnp.uint8)}
    full = jax.jit(jax.vmap(embed)).lower(obs).compile().memory_analysis()
    chunk = jax.jit(lambda o: map_worlds(embed, 256)(o)).lower(obs).compile().memory_analysis()
    print(name, n, "vmap temp %.2f GiB" % (full.temp_size_in_bytes / 2**30), "map(256) temp %.2f GiB" % (chunk.temp_size_in_bytes / 2**30), flush=True)
