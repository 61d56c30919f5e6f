"""CSV logs that survive restarts and version changes."""

import os


class CsvLog:
  """Appends one row per call to a CSV (log.csv, evals.csv); a row with new fields (a resumed
  run of a newer version) widens the header, earlier rows keeping those fields empty."""

  def __init__(self, path: str):
    self.path = path
    self.fields = None
    if os.path.exists(path):
      with open(path) as f:
        header = f.readline().strip()
      self.fields = header.split(",") if header else None

  def write(self, row: dict):
    if self.fields is None:
      self.fields = list(row)
      with open(self.path, "w") as f:
        f.write(",".join(self.fields) + "\n")
    new = [k for k in row if k not in self.fields]
    if new:
      with open(self.path) as f:
        rows = [line.rstrip("\n") for line in f.readlines()[1:]]
      self.fields += new
      tmp = self.path + ".tmp"
      with open(tmp, "w") as f:
        f.write(",".join(self.fields) + "\n")
        f.writelines(r + "," * len(new) + "\n" for r in rows)
      os.replace(tmp, self.path)
    with open(self.path, "a") as f:
      f.write(",".join(_fmt(row.get(k, "")) for k in self.fields) + "\n")


def _fmt(v) -> str:
  return f"{v:.6g}" if isinstance(v, float) else str(v)
