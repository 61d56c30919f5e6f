"""Binaries' logs without orbax's INFO lines (about 80 for every checkpoint saved).

Orbax logs each save's steps (array transfers, metadata, atomic renames) at INFO through absl's
logger, which our binaries show at INFO for their own messages. `hide_library_info()` drops the
INFO (and DEBUG) records of the named libraries there and keeps their warnings and errors;
`hidden_messages(prefix)` drops, while it lasts, the records of one message known to be harmless.
"""

import contextlib
import logging
from typing import Iterator, Sequence

LIBRARIES = ("orbax",)


class DropLibraryInfo(logging.Filter):
  """Drops records below WARNING whose source file lies in a package folder of `libraries`."""

  def __init__(self, libraries: Sequence[str] = LIBRARIES):
    super().__init__()
    self.parts = tuple("/%s/" % name for name in libraries)

  def filter(self, record: logging.LogRecord) -> bool:
    if record.levelno >= logging.WARNING:
      return True
    path = record.pathname.replace("\\", "/")
    return not any(part in path for part in self.parts)


def hide_library_info(libraries: Sequence[str] = LIBRARIES) -> None:
  """Adds the filter to absl's logger (where orbax logs) once; idempotent."""
  logger = logging.getLogger("absl")
  if not any(isinstance(f, DropLibraryInfo) for f in logger.filters):
    logger.addFilter(DropLibraryInfo(libraries))


class DropMessage(logging.Filter):
  """Drops log records whose message template starts with `prefix`."""

  def __init__(self, prefix: str):
    super().__init__()
    self.prefix = prefix

  def filter(self, record: logging.LogRecord) -> bool:
    return not str(record.msg).startswith(self.prefix)


@contextlib.contextmanager
def hidden_messages(prefix: str) -> Iterator[None]:
  """Drops absl-logger records (where orbax logs) whose message starts with `prefix`, at any
  level, inside the `with` block only."""
  logger = logging.getLogger("absl")
  drop = DropMessage(prefix)
  logger.addFilter(drop)
  try:
    yield
  finally:
    logger.removeFilter(drop)
