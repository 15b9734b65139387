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
from ...outputs import check_layout, check_output_dir, replacing, write_atomic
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
        """Create the directory and write ``config.toml`` (``force``: discard old results)."""
        self.parts.mkdir(parents=True, exist_ok=True)
        if force:
            for p in self.parts.glob("draw_*.json"):
                p.unlink()
            for p in (self.table_path, self.csv_path):
                p.unlink(missing_ok=True)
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

    def read_part(self, index: int, fingerprint: str) -> list[dict[str, Any]] | None:
        """The rows of a finished draw, ``None`` if missing, unreadable or from another config."""
        data = self._load(index)
        return data["rows"] if data and data.get("fingerprint") == fingerprint else None

    def _load(self, index: int) -> dict[str, Any] | None:
        try:
            data = json.loads(self.part_path(index).read_text())
        except (OSError, ValueError):  # missing, or not ours (parts are written atomically)
            return None
        ok = isinstance(data, dict) and data.get("draw") == index and "rows" in data
        return data if ok else None

    def scan(self, n: int, fingerprint: str) -> tuple[dict[int, list[dict[str, Any]]], list[int]]:
        """The finished draws among ``0..n-1``, and the draws whose part has another fingerprint.

        Returns:
            ``(done, foreign)``: the rows of each finished draw by index, and the indices
            whose part was written by another configuration or evaluator.
        """
        done, foreign = {}, []
        for p in sorted(self.parts.glob("draw_*.json")):
            try:
                i = int(p.stem.removeprefix("draw_"))
            except ValueError:
                continue
            data = self._load(i)
            if data is None:
                continue
            if data.get("fingerprint") != fingerprint:
                foreign.append(i)
            elif i < n:
                done[i] = data["rows"]
        return done, foreign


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
