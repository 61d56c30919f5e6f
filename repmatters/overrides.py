"""'name=value' command-line overrides, typed like the field they set (agent and sim configs)."""

from typing import Any, Tuple


def split_assignment(assignment: str, kind: str = "override") -> Tuple[str, str]:
  """'name=value' -> (name stripped, value text as given)."""
  if "=" not in assignment:
    raise ValueError("%s %r is not name=value" % (kind, assignment))
  name, text = assignment.split("=", 1)
  return name.strip(), text


def typed_like(current: Any, text: str) -> Any:
  """`text` converted to the type of the field's current value: bool (1 / true / yes / on),
  int, float, tuple of ints (colon-separated) or str; TypeError for any other type."""
  if isinstance(current, bool):
    return text.strip().lower() in ("1", "true", "yes", "on")
  if isinstance(current, int):
    return int(float(text))
  if isinstance(current, float):
    return float(text)
  if isinstance(current, tuple):
    return tuple(int(v) for v in text.split(":") if v)
  if isinstance(current, str):
    return text
  raise TypeError("a %s field cannot be set from the command line" % type(current).__name__)
