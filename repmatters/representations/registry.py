"""Representations of your own, behind the interface of the paper's models.

A factory `factory(size, image_size=..., **overrides) -> Representation` (see `interface`)
registered under a name is made, trained, checkpointed, loaded and used by the agent like the
built-in models:

  from repmatters import representations

  def make_edges(size, image_size=64, **overrides) -> representations.Representation: ...
  representations.register("edges", make_edges)
  rep = representations.make("edges", "medium")

Binaries run in their own process, so they find models registered by
- the modules named in $REPMATTERS_REPRESENTATIONS (comma-separated module names or .py file
  paths, imported when a name is not known yet; each calls `register`), e.g.
  `REPMATTERS_REPRESENTATIONS=my_lab/edges.py python experiments/train_agent.py --inputs=edges`;
- installed packages' entry points in the group "repmatters.representations", each named for
  its representation and pointing at its factory (pyproject.toml:
  `[project.entry-points."repmatters.representations"] edges = "my_lab.edges:make_edges"`).
`examples/custom_representation.py` is a complete one (a linear autoencoder).
"""

import importlib
import importlib.util
import os
import sys
from importlib import metadata
from typing import Callable, Dict, Optional, Tuple

ENV_VAR = "REPMATTERS_REPRESENTATIONS"
ENTRY_POINT_GROUP = "repmatters.representations"

Factory = Callable[..., "interface.Representation"]  # noqa: F821  (size, image_size, **overrides)

_FACTORIES: Dict[str, Factory] = {}
_plugins_loaded = False


def normalise(name: str) -> str:
  """The registry key of `name`: lower case, '-' as '_'."""
  return name.lower().replace("-", "_")


def add(name: str, factory: Factory, replace: bool = False) -> Factory:
  """Registers `factory` under `name` (see `representations.register`, which checks the name
  against the built-in models first)."""
  if not callable(factory):
    raise TypeError("the factory of representation %r is not callable: %r" % (name, factory))
  key = normalise(name)
  if not key.isidentifier():
    raise ValueError("representation name %r: use letters, digits and '_' (it names workdirs "
                     "and flags)" % name)
  old = _FACTORIES.get(key)
  if old is not None and old is not factory and not replace:
    raise ValueError("representation %r is already registered (by %s.%s); pass replace=True to "
                     "replace it" % (key, getattr(old, "__module__", "?"),
                                     getattr(old, "__qualname__", old)))
  _FACTORIES[key] = factory
  return factory


def remove(name: str) -> None:
  """Forgets a registered representation (tests)."""
  _FACTORIES.pop(normalise(name), None)


def names() -> Tuple[str, ...]:
  """Registered names, in registration order."""
  return tuple(_FACTORIES)


def lookup(name: str) -> Optional[Factory]:
  """The factory registered as `name`, loading the plugins once if it is not known yet."""
  key = normalise(name)
  if key not in _FACTORIES:
    load_plugins()
  return _FACTORIES.get(key)


def load_plugins(force: bool = False) -> None:
  """Imports the modules of $REPMATTERS_REPRESENTATIONS and registers the entry points (once)."""
  global _plugins_loaded
  if _plugins_loaded and not force:
    return
  _plugins_loaded = True
  for module in filter(None, (m.strip() for m in os.environ.get(ENV_VAR, "").split(","))):
    try:
      if module.endswith(".py"):
        _import_file(module, force)
      elif force and module in sys.modules:
        importlib.reload(sys.modules[module])   # registers again (after `remove`)
      else:
        importlib.import_module(module)
    except (ImportError, FileNotFoundError) as e:
      raise ImportError("%s names %r, which does not import: %s" % (ENV_VAR, module, e)) from e
  for entry in metadata.entry_points(group=ENTRY_POINT_GROUP):
    if normalise(entry.name) not in _FACTORIES:
      add(entry.name, entry.load())


def _import_file(path: str, force: bool = False) -> None:
  """Imports the module file at `path` (once per absolute path unless `force`)."""
  path = os.path.abspath(path)
  name = "repmatters_plugin_" + os.path.splitext(os.path.basename(path))[0]
  if not force and getattr(sys.modules.get(name), "__file__", None) == path:
    return
  spec = importlib.util.spec_from_file_location(name, path)
  if spec is None or not os.path.exists(path):
    raise FileNotFoundError("no module file %s" % path)
  module = importlib.util.module_from_spec(spec)
  sys.modules[name] = module
  spec.loader.exec_module(module)
