"""The bench's CAN database: ``canloop.dbc`` is the single source of truth for frame layout."""

from __future__ import annotations

from pathlib import Path

from core import lazy_mf4

lazy_mf4.install()  # before cantools, which imports python-can (its MF4 module on first use)

import cantools  # noqa: E402
from cantools.database.can import Database  # noqa: E402

from core.errors import CanloopError  # noqa: E402

DBC_PATH = Path(__file__).with_name("canloop.dbc")

E2E_DATA_ID_ATTRIBUTE = "E2EDataID"
"""Custom message attribute (``BA_DEF_ BO_ "E2EDataID" INT 0 255``): the Profile 2 data ID."""


def load_database(path: str | Path = DBC_PATH, *, strict: bool = True) -> Database:
    """Load a CAN database (default: the project DBC) with cantools, strict by default.

    Raises CanloopError with a one-line message if the file is missing or does not parse.
    """
    path = Path(path)
    if not path.is_file():
        raise CanloopError(f"DBC file not found: {path}")
    try:
        database = cantools.database.load_file(path, database_format="dbc", strict=strict)
    except Exception as error:  # cantools raises several unrelated types on bad input
        first_line = str(error).splitlines()[0] if str(error) else type(error).__name__
        raise CanloopError(f"cannot load DBC {path}: {first_line}") from None
    if not isinstance(database, Database):
        raise CanloopError(f"{path} is not a CAN database")
    return database


def e2e_data_id(message: cantools.database.can.Message) -> int | None:
    """The message's E2E Profile 2 data ID from its ``E2EDataID`` attribute, or None if unset."""
    attributes = message.dbc.attributes if message.dbc is not None else {}
    attribute = attributes.get(E2E_DATA_ID_ATTRIBUTE)
    return None if attribute is None else int(attribute.value)


def _cell(value: object) -> str:
    """Markdown table cell: pipes escaped, None as an empty cell."""
    return "" if value is None else str(value).replace("|", "\\|")


def _number(value: float | None) -> str:
    """Compact number for a table: 0.001, 8388.607, 30 (no trailing .0)."""
    if value is None:
        return ""
    return f"{value:.10g}"


def markdown_message_table(database: Database | None = None) -> str:
    """The message and signal tables of ``database`` (default: the project DBC) as Markdown.

    docs/can.md embeds this output verbatim; a test keeps the two identical.
    """
    database = database if database is not None else load_database()
    messages = sorted(database.messages, key=lambda message: message.frame_id)
    lines = [
        "| Id | Message | DLC | Sender | Receivers | Cycle [ms] | E2E data ID | Comment |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for message in messages:
        receivers = sorted({node for signal in message.signals for node in signal.receivers})
        lines.append(
            f"| 0x{message.frame_id:03X} | {message.name} | {message.length} "
            f"| {_cell(', '.join(message.senders))} | {_cell(', '.join(receivers))} "
            f"| {_cell(message.cycle_time)} | {_cell(e2e_data_id(message))} "
            f"| {_cell(message.comment)} |"
        )
    lines += [
        "",
        "| Message | Signal | Start bit | Bits | Signed | Scale | Offset | Min | Max | Unit "
        "| Comment |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for message in messages:
        for signal in sorted(message.signals, key=lambda signal: signal.start):
            comment = signal.comment or ""
            if signal.choices:
                choices = ", ".join(f"{int(raw)} = {name}" for raw, name in signal.choices.items())
                comment = f"{comment} ({choices})".strip()
            lines.append(
                f"| {message.name} | {signal.name} | {signal.start} | {signal.length} "
                f"| {'yes' if signal.is_signed else 'no'} | {_number(signal.scale)} "
                f"| {_number(signal.offset)} | {_number(signal.minimum)} "
                f"| {_number(signal.maximum)} | {_cell(signal.unit)} | {_cell(comment)} |"
            )
    return "\n".join(lines) + "\n"
