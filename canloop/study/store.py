"""A study's output folder: rows streamed to disk as they arrive, so the parent never holds
the table in memory while the study runs.

    DIR/study.json        spec name, hash, source text, cell count, columns (written first)
    DIR/parts/*.parquet   row batches, each written to a temporary name and renamed: a batch
                          is either entirely there or absent (a killed study loses at most
                          the rows of its unflushed batch, which ``--resume`` reruns)
    DIR/results.csv       the same rows as CSV, appended batch by batch after each part
    DIR/results.parquet   every row sorted by cell index (written by :meth:`finalize`)

``--resume`` checks the spec hash and skips the cells whose id is in a part.
"""

from __future__ import annotations

import csv
import json
import math
import os
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from core.errors import CanloopError

STUDY_FILE = "study.json"
PARTS = "parts"
TABLE = "results.parquet"
CSV_TABLE = "results.csv"

_STRING_COLUMNS = ("cell_id", "scenario", "group", "label", "law", "transport", "variant",
                   "status", "error")
_INT_COLUMNS = ("index", "seed", "plant_seed", "command_delay", "attempts")


def column_type(name: str) -> str:
    if name in _STRING_COLUMNS or name.startswith("option."):
        return "string"
    if name in _INT_COLUMNS:
        return "int64"
    return "float64"


def schema(columns: Sequence[str]) -> Any:
    import pyarrow as pa

    types = {"string": pa.string(), "int64": pa.int64(), "float64": pa.float64()}
    return pa.schema([(name, types[column_type(name)]) for name in columns])


class ResultStore:
    """Appends rows in batches (``flush_rows`` rows or ``flush_seconds``, whichever first)."""

    def __init__(self, folder: Path, columns: Sequence[str], flush_rows: int = 200,
                 flush_seconds: float = 5.0) -> None:
        self.folder = folder
        self.columns = list(columns)
        self.flush_rows = flush_rows
        self.flush_seconds = flush_seconds
        self.buffer: list[dict[str, Any]] = []
        self.last_flush = time.monotonic()
        self.parts = folder / PARTS
        self.part_number = len(list(self.parts.glob("part-*.parquet"))) if self.parts.is_dir() \
            else 0

    # ---- set-up and resume
    @staticmethod
    def prepare(folder: Path, spec_hash: str, info: dict[str, Any], resume: bool) -> set[str]:
        """Create (or check, for ``resume``) the folder; the ids of the cells already done."""
        study_file = folder / STUDY_FILE
        if folder.exists() and not folder.is_dir():
            raise CanloopError(f"{folder}: exists and is not a folder")
        if study_file.is_file():
            try:
                previous = json.loads(study_file.read_text())
            except (OSError, ValueError) as error:
                raise CanloopError(f"{study_file}: unreadable ({error})") from None
            if not resume:
                raise CanloopError(f"{folder} already holds a study ({previous.get('name')}); "
                                   "give --resume to continue it or another -o folder")
            if previous.get("spec_hash") != spec_hash:
                raise CanloopError(
                    f"cannot resume: {folder} holds a study of a different spec "
                    f"({previous.get('name')}, hash {previous.get('spec_hash')} != {spec_hash})"
                )
            done = set(ResultStore.read_column(folder, "cell_id"))
            ResultStore.rewrite_csv(folder)
            return done
        if folder.is_dir() and any(folder.iterdir()):
            raise CanloopError(f"{folder} is not empty and holds no study; give another -o folder")
        try:
            (folder / PARTS).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise CanloopError(f"cannot create {folder}: {error.strerror}") from None
        _write_atomic(study_file, json.dumps({**info, "spec_hash": spec_hash}, indent=1))
        return set()

    @staticmethod
    def part_files(folder: Path) -> list[Path]:
        return sorted((folder / PARTS).glob("part-*.parquet"))

    @staticmethod
    def read_column(folder: Path, name: str) -> list[Any]:
        import pyarrow.parquet as pq

        values: list[Any] = []
        for part in ResultStore.part_files(folder):
            values.extend(pq.read_table(part, columns=[name]).column(name).to_pylist())
        return values

    @staticmethod
    def rewrite_csv(folder: Path) -> None:
        """results.csv from the parts (drops a line half-written by a killed study)."""
        table = read_parts(folder)
        path = folder / CSV_TABLE
        tmp = path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as handle:
            writer = csv.writer(handle)
            writer.writerow(table.column_names)
            for batch in table.to_batches(1000):
                for row in zip(*(column.to_pylist() for column in batch.columns), strict=True):
                    writer.writerow(_csv_value(v) for v in row)
        os.replace(tmp, path)

    # ---- streaming
    def add(self, row: dict[str, Any]) -> None:
        self.buffer.append(row)
        if (len(self.buffer) >= self.flush_rows
                or time.monotonic() - self.last_flush >= self.flush_seconds):
            self.flush()

    def flush(self) -> None:
        """Write the buffered rows as one part (atomic) and append them to the CSV."""
        self.last_flush = time.monotonic()
        if not self.buffer:
            return
        import pyarrow as pa
        import pyarrow.parquet as pq

        rows, self.buffer = self.buffer, []
        table = pa.Table.from_pylist([{c: row.get(c) for c in self.columns} for row in rows],
                                     schema=schema(self.columns))
        self.part_number += 1
        part = self.parts / f"part-{self.part_number:06d}.parquet"
        tmp = part.with_suffix(".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, part)
        path = self.folder / CSV_TABLE
        new = not path.exists()
        with path.open("a", newline="") as handle:
            writer = csv.writer(handle)
            if new:
                writer.writerow(self.columns)
            writer.writerows([_csv_value(row.get(c)) for c in self.columns] for row in rows)

    def finalize(self) -> Path:
        """Flush, then write results.parquet (sorted by index) and a matching results.csv."""
        import pyarrow.parquet as pq

        self.flush()
        table = read_parts(self.folder)
        path = self.folder / TABLE
        tmp = path.with_suffix(".tmp")
        pq.write_table(table, tmp)
        os.replace(tmp, path)
        self.rewrite_csv(self.folder)
        return path


def read_parts(folder: Path) -> Any:
    """Every row of the parts as one pyarrow Table sorted by cell index."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    parts = ResultStore.part_files(folder)
    info = json.loads((folder / STUDY_FILE).read_text())
    if not parts:
        return schema(info["columns"]).empty_table()
    table = pa.concat_tables([pq.read_table(p) for p in parts])
    return table.sort_by("index")


def read_table(folder: Path) -> Any:
    """A finished (or interrupted) study's table: results.parquet, else the parts."""
    import pyarrow.parquet as pq

    if not (folder / STUDY_FILE).is_file():
        raise CanloopError(f"{folder}: not a study folder (no {STUDY_FILE})")
    if (folder / TABLE).is_file():
        return pq.read_table(folder / TABLE)
    return read_parts(folder)


def _csv_value(value: object) -> object:
    if value is None:
        return ""
    if isinstance(value, float):
        return "nan" if math.isnan(value) else repr(value)
    return value


def _write_atomic(path: Path, text: str) -> None:
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(text)
    os.replace(tmp, path)
