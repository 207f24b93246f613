"""Reference trajectories from and to files (the file edge of core.reference).

Parsing and validation live in :class:`core.reference.ReferenceTrajectory`
(``parse_csv``, ``parse_authors``, ``csv_text``); this module only reads and writes files.
Every problem is a one-line ValueError naming the file (and line/column where it applies).
"""

from __future__ import annotations

from pathlib import Path

from core.reference import ReferenceTrajectory


def _read_text(path: Path) -> str:
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ValueError(f"{path}: file not found") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ValueError(f"{path}: cannot read ({error})") from None


def read_reference_csv(path: str | Path, ts: float | None = None) -> ReferenceTrajectory:
    """A CSV of sampled references (format: core/reference.py, docs/planner.md)."""
    path = Path(path)
    return ReferenceTrajectory.parse_csv(_read_text(path), str(path), ts)


def read_authors_file(
    path: str | Path, start_column: int = 1, ts: float = 0.1
) -> ReferenceTrajectory:
    """The authors' planner file (e.g. ../shared/data/planner_references_100ms.txt)."""
    path = Path(path)
    return ReferenceTrajectory.parse_authors(_read_text(path), str(path), start_column, ts)


def write_reference_csv(reference: ReferenceTrajectory, path: str | Path) -> None:
    """Write the CSV format (a reload with read_reference_csv is bit-exact)."""
    Path(path).write_text(reference.csv_text(), encoding="utf-8")
