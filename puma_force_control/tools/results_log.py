"""Results streamed to disk as runs finish, and read back to resume (ROS-free).

``OUT/results.jsonl`` holds one JSON line per finished run, appended (and flushed) by the driver
as each result arrives::

    {"key": sha1 of RunSpec.key, "group": ..., "label": ..., "backend": ..., "exit_code": 0,
     "error": "", "wall_time": 1.23, "metrics": {...RunMetrics} or null,
     "details": {...} (e.g. a map cell's class), "series": "runs/<group>/<run>/series.npz" or null}

RunSpec.key is the run's merged parameters (identical parameters, identical run), so a line
stands for every spec with those parameters. The series a report is drawn from are saved beside
the run (``series.npz``: the RunSeries' arrays, its timeline and its extras; the labels are the
spec's own), so a resumed campaign rebuilds the report without running a finished run again. A
line cut short by a kill, a record that does not fit (a field more or less than the ones above,
metrics that are no RunMetrics, a value of the wrong type) and a run recorded with an error are
not restored: ``--resume`` runs them again, and names the lines that did not fit
(``ResultsLog.unfit``).
"""
import dataclasses
import hashlib
import json
import math
from pathlib import Path

import numpy as np

from puma_force_control.analysis import RunMetrics, RunSeries

FILE_NAME = "results.jsonl"
SERIES_NAME = "series.npz"
ARRAYS = ("t", "tip", "force", "reference", "desired_force")
RECORD_FIELDS = ("key", "group", "label", "backend", "exit_code", "error", "wall_time", "metrics",
                 "details", "series")


def run_key(spec) -> str:
    """The record's key: a digest of RunSpec.key (the merged parameters)."""
    return hashlib.sha1(spec.key.encode("utf-8")).hexdigest()


def save_series(series: RunSeries, path: Path):
    """A RunSeries' numbers as .npz (labels excluded: they are the spec's)."""
    extra = {}
    for name, value in series.extra.items():
        extra["extra." + name] = np.asarray(value)
    switch = float("nan") if series.switch_time is None else float(series.switch_time)
    np.savez_compressed(path, **{name: getattr(series, name) for name in ARRAYS},
                        timeline=np.array([series.path_start, series.path_end, switch]), **extra)


def load_series(path: Path, labels=None) -> RunSeries:
    with np.load(path) as data:
        path_start, path_end, switch = (float(v) for v in data["timeline"])
        extra = {}
        for name in data.files:
            if name.startswith("extra."):
                value = data[name]
                extra[name[len("extra."):]] = value.item() if value.ndim == 0 else value
        return RunSeries(**{name: data[name] for name in ARRAYS}, path_start=path_start,
                         path_end=path_end, switch_time=None if math.isnan(switch) else switch,
                         labels=labels or {}, extra=extra)


def record_problem(record) -> str:
    """'' if a results.jsonl record can be restored, else why not (the first problem)."""
    if not isinstance(record, dict):
        return "not a JSON record (a line cut short?)"
    extra = sorted(set(record) - set(RECORD_FIELDS))
    missing = [name for name in RECORD_FIELDS if name not in record]
    if extra or missing:
        return ", ".join(([f"unknown field(s) {', '.join(extra)}"] if extra else [])
                         + ([f"missing field(s) {', '.join(missing)}"] if missing else []))
    for name, types in (("key", str), ("group", str), ("label", str), ("backend", str),
                        ("exit_code", int), ("error", str), ("wall_time", (int, float)),
                        ("metrics", (dict, type(None))), ("details", dict),
                        ("series", (str, type(None)))):
        if not isinstance(record[name], types) or isinstance(record[name], bool):
            return f"{name} is {type(record[name]).__name__}"
    metrics = record["metrics"]
    if metrics is not None:
        fields = {f.name for f in dataclasses.fields(RunMetrics)}
        required = {f.name for f in dataclasses.fields(RunMetrics)
                    if f.default is dataclasses.MISSING}
        extra, missing = sorted(set(metrics) - fields), sorted(required - set(metrics))
        if extra or missing:
            return "metrics: " + ", ".join(
                ([f"unknown field(s) {', '.join(extra)}"] if extra else [])
                + ([f"missing field(s) {', '.join(missing)}"] if missing else []))
    return ""


class ResultsLog:
    """OUT/results.jsonl: ``append`` each result as it finishes, ``load`` the finished ones."""

    def __init__(self, out_dir: Path, save_series=True):
        self.out_dir = Path(out_dir)
        self.path = self.out_dir / FILE_NAME
        self.save_series = save_series
        self.unfit = []

    def start(self, resume: bool) -> dict:
        """The records to keep ({key: record}); a fresh start empties the file."""
        self.out_dir.mkdir(parents=True, exist_ok=True)
        if not resume:
            self.path.write_text("")
            return {}
        return self.load()

    def load(self) -> dict:
        """{key: record} of the runs that finished without an error (the last line of a key
        wins; a truncated or unreadable line is skipped)."""
        records = {}
        self.unfit = []   # (line number, what it says of its run, why it was not restored)
        if not self.path.is_file():
            return records
        for number, line in enumerate(self.path.read_text(encoding="utf-8").splitlines(), 1):
            try:
                record = json.loads(line)
            except ValueError:
                record = None
            problem = record_problem(record)
            if problem:
                label = record.get("label") if isinstance(record, dict) else None
                self.unfit.append((number, label if isinstance(label, str) else "", problem))
                if isinstance(record, dict) and isinstance(record.get("key"), str):
                    records.pop(record["key"], None)   # it replaced an older record of its run
                continue
            key = record["key"]
            if record.get("error"):
                records.pop(key, None)
            else:
                records[key] = record
        return records

    def append(self, result, backend: str):
        series_file = None
        if self.save_series and result.series is not None and result.spec.directory is not None:
            result.spec.directory.mkdir(parents=True, exist_ok=True)
            target = result.spec.directory / SERIES_NAME
            save_series(result.series, target)
            series_file = str(target.relative_to(self.out_dir)) if target.is_relative_to(
                self.out_dir) else str(target)
        record = {"key": run_key(result.spec), "group": result.spec.group,
                  "label": result.spec.label, "backend": backend,
                  "exit_code": result.exit_code, "error": result.error,
                  "wall_time": round(result.wall_time, 3),
                  "metrics": result.metrics.as_dict() if result.metrics is not None else None,
                  "details": getattr(result, "details", None) or {}, "series": series_file}
        with open(self.path, "a", encoding="utf-8") as f:
            f.write(json.dumps(record) + "\n")
            f.flush()

    def restore(self, spec, record, make_result, labels=None):
        """A RunResult for ``spec`` from its record (``make_result(spec, exit_code,
        wall_time)`` builds the empty result), its series loaded where it was saved."""
        result = make_result(spec, record.get("exit_code", 0), float(record.get("wall_time", 0.0)))
        result.error = record.get("error", "")
        if record.get("metrics") is not None:
            result.metrics = RunMetrics(**record["metrics"])
        if record.get("series"):
            path = Path(record["series"])
            result.series = load_series(path if path.is_absolute() else self.out_dir / path,
                                        labels)
        if hasattr(result, "details"):
            result.details = dict(record.get("details") or {})
        return result
