"""repmatters: "Representation Matters" reproduced end to end in JAX + MuJoCo MJX."""

from repmatters import cpu_flags as _cpu_flags  # noqa: F401  (sets XLA_FLAGS before jax loads)

__version__ = "0.1.0"
