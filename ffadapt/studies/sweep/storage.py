"""A sweep's output directory: its configuration, one part per finished draw, the table.

Parts (``parts/draw_NNNNNN.json``) are written by the driver as results arrive, atomically,
so that a restart redoes only the draws without one; the table (``sweep.parquet``, and
``sweep.csv``) is written once every draw has its part.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from ..._version import __version__
from ...exceptions import ConfigError
from ...outputs import (
    check_layout,
    check_output_dir,
    check_writable,
    make_dirs,
    replacing,
    write_atomic,
    write_error,
)
from ...validation import load_json, read_regular_file
from .config import SweepConfig, _read_toml, _to_toml, _toml_value, config_from_dict
from .draws import DRAW_COLUMNS
from .evaluation import METRIC_COLUMNS, RUNS, STATUS_COLUMNS


class SweepDirectory:
    """A sweep's output directory: ``config.toml``, ``parts/``, ``sweep.parquet``, plots.

    Args:
        path: the directory (created by :meth:`start`, not here).
    """

    def __init__(self, path: str | os.PathLike[str]) -> None:
        """Name the files of the directory; nothing is read or written yet."""
        self.path = Path(path)
        self.parts = self.path / "parts"
        self.config_path = self.path / "config.toml"
        self.table_path = self.path / "sweep.parquet"
        self.csv_path = self.path / "sweep.csv"

    def check_config(self, config: SweepConfig, force: bool = False) -> None:
        """Refuse a path that is not this configuration's sweep directory.

        Refused: a path that is not a sweep directory (a file, or a non-empty directory
        without ``config.toml``: someone else's files, which even ``force`` keeps), and one
        holding another configuration's sweep (unless ``force``).

        Raises:
            ConfigError: the path is refused.
        """
        check_output_dir(self.path, marker=self.config_path.name, what="sweep directory")
        from .report import PLOT_NAMES  # here: report imports this module

        check_layout(
            self.path,
            files=[self.config_path.name, self.table_path.name, self.csv_path.name, *PLOT_NAMES],
            dirs=[self.parts.name],
        )
        if self.parts.is_dir():  # each part is a file this sweep replaces
            check_layout(self.parts, files=[p.name for p in self.parts.glob("draw_*.json")])
        if force or not self.config_path.exists():
            return
        try:
            old = config_from_dict(_read_toml(self.config_path), str(self.config_path))
        except ConfigError as e:
            raise ConfigError(
                f"{self.path} holds an unreadable sweep ({e}); --force to replace"
            ) from e
        diff = _diff(old.identity(), config.identity())
        if diff:
            raise ConfigError(
                f"{self.path} holds a sweep with another configuration ({'; '.join(diff[:3])}); "
                "use another --out, or --force to discard it"
            )

    def start(self, config: SweepConfig, n: int, force: bool = False) -> None:
        """Create the directory and write ``config.toml`` (``force``: discard old results).

        Raises:
            OutputError: it cannot be written (read-only, a full disk), in one line.
        """
        make_dirs(self.parts, "sweep directory")
        check_writable(self.parts, "sweep directory")
        if force:
            try:
                for p in self.parts.glob("draw_*.json"):
                    p.unlink()
                for p in (self.table_path, self.csv_path):
                    p.unlink(missing_ok=True)
            except OSError as e:
                raise write_error(p, e) from e
        header = (
            f"# ffadapt {__version__} sweep configuration (resolved); last started with "
            f"n = {n}\n# only [report] may change when resuming into this directory"
        )
        _write_atomic(self.config_path, _to_toml(config.to_dict(), header))

    def part_path(self, index: int) -> Path:
        """The part file of draw ``index``: ``parts/draw_NNNNNN.json``."""
        return self.parts / f"draw_{index:06d}.json"

    def write_part(self, index: int, rows: list[dict[str, Any]], fingerprint: str) -> None:
        """Write the rows of finished draw ``index`` atomically, tagged with ``fingerprint``.

        The fingerprint (of the configuration and evaluator) lets :meth:`read_part` and
        :meth:`scan` tell this sweep's parts from another's.
        """
        text = json.dumps({"draw": index, "fingerprint": fingerprint, "rows": rows})
        _write_atomic(self.part_path(index), text)

    def read_part(
        self, index: int, fingerprint: str, config: SweepConfig | None = None
    ) -> list[dict[str, Any]] | None:
        """The rows of a finished draw; ``None`` if missing, damaged or from another config.

        Damaged: not a regular file, not JSON, or rows that are not this draw's
        (:func:`check_rows`, with the draw recomputed from ``config`` when given).
        """
        data = self._load(index)
        if not data or data.get("fingerprint") != fingerprint:
            return None
        return data["rows"] if check_rows(data["rows"], index, config) is None else None

    def _load(self, index: int) -> dict[str, Any] | None:
        raw = read_regular_file(self.part_path(index), MAX_PART_BYTES)
        if raw is None:  # missing, or not a regular file (a FIFO is never waited on)
            return None
        try:
            data = load_json(raw)
        except ValueError:  # not ours (parts are written atomically), or nested too deep
            return None
        ok = isinstance(data, dict) and data.get("draw") == index and "rows" in data
        return data if ok else None

    def scan(
        self, n: int, fingerprint: str, config: SweepConfig | None = None
    ) -> tuple[dict[int, list[dict[str, Any]]], list[int], list[int]]:
        """The finished draws among ``0..n-1``, those of another fingerprint, the damaged ones.

        Returns:
            ``(done, foreign, damaged)``: the rows of each finished draw by index; the
            indices whose part was written by another configuration or evaluator; the
            indices below ``n`` whose part is unreadable or whose rows are not the draw's
            (:func:`check_rows`): they are evaluated again, and their part replaced.
        """
        done, foreign, damaged = {}, [], []
        for p in sorted(self.parts.glob("draw_*.json")):
            try:
                i = int(p.stem.removeprefix("draw_"))
            except ValueError:
                continue
            if i < 0 or p.name != self.part_path(i).name:  # draw_1.json is not draw_000001
                continue
            data = self._load(i)
            if data is None:
                if i < n:
                    damaged.append(i)
                continue
            if data.get("fingerprint") != fingerprint:
                foreign.append(i)
            elif i < n:
                if check_rows(data["rows"], i, config) is None:
                    done[i] = data["rows"]
                else:
                    damaged.append(i)
        return done, foreign, damaged


#: the largest part file read [bytes] (a part holds two rows of a few kB)
MAX_PART_BYTES = 10_000_000


def _is_number(x: object) -> bool:
    return isinstance(x, (int, float)) and not isinstance(x, bool)


def check_rows(rows: object, index: int, config: SweepConfig | None = None) -> str | None:
    """Why ``rows`` are not the table rows of draw ``index``, or None if they are.

    They must be one row per run of :data:`RUNS` (no other, none twice), each a JSON object
    with ``draw == index``, the draw's columns (equal to the draw recomputed from ``config``
    when given), the metric columns and any other metrics as numbers (NaN allowed), and
    ``diverged`` a bool, ``stop_reason`` and ``message`` strings, ``wall_time`` a number.
    """
    if not isinstance(rows, list) or len(rows) != len(RUNS):
        return f"expected {len(RUNS)} rows, got {type(rows).__name__} of {_length(rows)}"
    if not all(isinstance(r, dict) for r in rows):
        return "a row is not a JSON object"
    runs = [r.get("run") for r in rows]
    if sorted(map(str, runs)) != sorted(RUNS) or len(set(map(str, runs))) != len(RUNS):
        return f"rows of runs {runs}, expected one of each of {list(RUNS)}"
    expected = None
    if config is not None:
        from .draws import make_draw

        expected = make_draw(config, index).columns()
    for r in rows:
        draw = r.get("draw")
        if not isinstance(draw, int) or isinstance(draw, bool) or draw != index:
            return f"a row of draw {draw!r} in the part of draw {index}"
        for k in (*DRAW_COLUMNS, *METRIC_COLUMNS, "wall_time"):
            if k not in r or not _is_number(r[k]):
                return f"column {k!r} is {r.get(k)!r}, expected a number"
        if expected is not None and any(
            not math.isclose(r[k], v, rel_tol=1e-12, abs_tol=1e-300) for k, v in expected.items()
        ):
            return f"the draw's columns are not those of draw {index}"
        for k, types in (("diverged", (bool,)), ("stop_reason", (str,)), ("message", (str,))):
            if not isinstance(r.get(k), types):
                return f"column {k!r} is {r.get(k)!r}, expected {types[0].__name__}"
        other = set(r) - {"draw", "run", *DRAW_COLUMNS, *METRIC_COLUMNS, *STATUS_COLUMNS}
        if any(not isinstance(k, str) or not _is_number(r[k]) for k in other):
            return "an extra metric that is not a number"
    return None


def _length(x: object) -> str:
    return f"length {len(x)}" if isinstance(x, (list, dict, str)) else "no length"


def _diff(old: Mapping[str, Any], new: Mapping[str, Any], prefix: str = "") -> list[str]:
    out = []
    for k in sorted(set(old) | set(new)):
        a, b = old.get(k), new.get(k)
        if isinstance(a, Mapping) and isinstance(b, Mapping) and prefix.count(".") < 1:
            out += _diff(a, b, f"{prefix}{k}.")
        elif a != b:
            out.append(
                f"{prefix}{k} was {_toml_value(a) if a is not None else 'unset'}, "
                f"now {_toml_value(b) if b is not None else 'unset'}"
            )
    return out


def _write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file in the same directory, ``fsync`` and ``os.replace``.

    A reader (or a restart after a crash) sees the old file or the new one, never half of one
    (:func:`ffadapt.outputs.write_atomic`).
    """
    write_atomic(path, text, fsync=True)


# --------------------------------------------------------------------------- table


def rows_to_table(rows: list[dict[str, Any]], config: SweepConfig | None = None) -> Any:
    """A ``pyarrow.Table`` of sweep rows sorted by draw and run, with a fixed schema."""
    import pyarrow as pa

    rows = sorted(rows, key=lambda r: (r["draw"], RUNS.index(r["run"])))
    extra = sorted(
        {k for r in rows for k in r}
        - {"draw", "run", *DRAW_COLUMNS, *METRIC_COLUMNS, *STATUS_COLUMNS}
    )
    floats = (*DRAW_COLUMNS, *METRIC_COLUMNS, *extra)
    arrays = {
        "draw": pa.array([r["draw"] for r in rows], pa.int64()),
        "run": pa.array([r["run"] for r in rows], pa.string()),
    }
    for k in floats:
        arrays[k] = pa.array([float(r.get(k, math.nan)) for r in rows], pa.float64())
    arrays["diverged"] = pa.array([bool(r["diverged"]) for r in rows], pa.bool_())
    arrays["stop_reason"] = pa.array([str(r.get("stop_reason", "")) for r in rows], pa.string())
    arrays["message"] = pa.array([str(r["message"]) for r in rows], pa.string())
    arrays["wall_time"] = pa.array([float(r["wall_time"]) for r in rows], pa.float64())
    table = pa.table(arrays)
    if config is not None:
        table = table.replace_schema_metadata(
            {"ffadapt.version": __version__, "ffadapt.studies.sweep.config": config.to_toml()}
        )
    return table


def read_table(path: str | os.PathLike[str]) -> Any:
    """A sweep table (``sweep.parquet``) as a ``pyarrow.Table``."""
    import pyarrow.parquet as pq

    return pq.read_table(path)


def _write_outputs(table: Any, d: SweepDirectory, csv: bool) -> None:
    import pyarrow.csv
    import pyarrow.parquet as pq

    for path, write, wanted in ((d.table_path, pq.write_table, True),
                                (d.csv_path, pyarrow.csv.write_csv, csv)):  # fmt: skip
        if not wanted:
            continue
        with replacing(path) as tmp:
            write(table, str(tmp))
