"""'name=value' overrides: typed like their field, and errors that say what was wrong."""

import pytest

from repmatters import overrides


def test_values_take_the_type_of_the_field():
  assert overrides.typed_like(3, "1e6") == 1_000_000 and overrides.typed_like(3, " 7") == 7
  assert overrides.typed_like(0.5, "2") == 2.0
  assert overrides.typed_like(True, "off") is False and overrides.typed_like(False, "Yes") is True
  assert overrides.typed_like((1,), "64:64") == (64, 64)
  assert overrides.typed_like("a", "b=c") == "b=c"
  assert overrides.split_assignment(" batch_size =8") == ("batch_size", "8")


@pytest.mark.parametrize("current,text,message", [
    (3, "2.5", r"^n: cannot read '2.5' as int \('2.5' is not an integer\)$"),
    (3, "2,batch_size=4", r"one name=value per override"),
    (True, "flase", r"'flase' is not a boolean"),
    (0.5, "fast", r"^n: cannot read 'fast' as float"),
    ((1,), "64:6.5", r"'6.5' is not an integer"),
    ((1,), "4,4,4", r"colon-separated, e\.g\. 4:4:4"),
])
def test_bad_text_names_the_field_and_the_reason(current, text, message):
  with pytest.raises(ValueError, match=message):
    overrides.typed_like(current, text, "n")


def test_other_field_types_and_bad_assignments_are_refused():
  with pytest.raises(TypeError, match="n: a list field cannot be set"):
    overrides.typed_like([1], "2", "n")
  with pytest.raises(ValueError, match="override 'batch_size' is not name=value"):
    overrides.split_assignment("batch_size")
