"""Binaries' logs without orbax's INFO lines (about 80 for every checkpoint saved).

Orbax logs each save's steps (array transfers, metadata, atomic renames) at INFO through absl's
logger, which our binaries show at INFO for their own messages. `hide_library_info()` drops the
INFO (and DEBUG) records of the named libraries there and keeps their warnings and errors.
"""

import logging
from typing import Sequence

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
