"""Imports of the experiments/ binaries as modules (they are scripts, not a package)."""

import importlib.util
import os
import sys

ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
EXPERIMENTS = os.path.join(ROOT, "experiments")


def load(name: str):
  """experiments/<name>.py as a module (cached in sys.modules under experiments_<name>)."""
  key = "experiments_" + name
  if key not in sys.modules:
    if EXPERIMENTS not in sys.path:
      sys.path.insert(0, EXPERIMENTS)
    spec = importlib.util.spec_from_file_location(key, os.path.join(EXPERIMENTS, name + ".py"))
    module = importlib.util.module_from_spec(spec)
    sys.modules[key] = module
    spec.loader.exec_module(module)
  return sys.modules[key]
