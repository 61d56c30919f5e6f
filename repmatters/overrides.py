"""'name=value' command-line overrides, typed like the field they set (agent and sim configs)."""

from typing import Any, Tuple

_TRUE = ("1", "true", "yes", "on")
_FALSE = ("0", "false", "no", "off")


def split_assignment(assignment: str, kind: str = "override") -> Tuple[str, str]:
  """'name=value' -> (name stripped, value text as given)."""
  if "=" not in assignment:
    raise ValueError("%s %r is not name=value" % (kind, assignment))
  name, text = assignment.split("=", 1)
  return name.strip(), text


def _integer(text: str) -> int:
  value = float(text)  # '1e6' is a million; '2.5' is no integer
  if not value.is_integer():
    raise ValueError("%r is not an integer" % text)
  return int(value)


def typed_like(current: Any, text: str, name: str = "") -> Any:
  """`text` converted to the type of the field's current value: bool (1 / true / yes / on or
  0 / false / no / off), int, float, tuple of ints (colon-separated) or str. ValueError, naming
  `name`, for text that is not such a value; TypeError for a field of any other type."""
  field = "%s: " % name if name else ""
  try:
    if isinstance(current, bool):
      word = text.strip().lower()
      if word not in _TRUE + _FALSE:
        raise ValueError("%r is not a boolean (%s or %s)" % (text, "/".join(_TRUE),
                                                             "/".join(_FALSE)))
      return word in _TRUE
    if isinstance(current, int):
      return _integer(text)
    if isinstance(current, float):
      return float(text)
    if isinstance(current, tuple):
      return tuple(_integer(v) for v in text.split(":") if v)
  except ValueError as e:
    hint = (" (one name=value per override)" if "," in text and "=" in text else
            " (a tuple's values are colon-separated, e.g. 4:4:4)"
            if isinstance(current, tuple) and "," in text else "")
    raise ValueError("%scannot read %r as %s (%s)%s"
                     % (field, text, type(current).__name__, e, hint)) from None
  if isinstance(current, str):
    return text
  raise TypeError("%sa %s field cannot be set from the command line"
                  % (field, type(current).__name__))
