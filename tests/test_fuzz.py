"""Fuzzing (hypothesis) of everything that reads outside input, except the codec (its own
tests): the scenario loader, the log readers (candump, ASC, BLF), the replay engine, and the
FMU parameter setting. No exception escapes but the documented one-line ones, and every
rejection has a reason."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path
from typing import Any

import can
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from can_bridge.codec import RejectReason, SampleKind
from can_bridge.faults import FaultSpec, parse_faults
from can_bridge.logs import ReadDefect, read_log
from can_bridge.sample_table import replayed_table, sample_table
from canloop.replay.compare import compare_tables
from canloop.replay.driver import replay_offline
from canloop.scenarios import load_scenario
from controllers.registry import make_controller
from core.errors import CanloopError
from fmu.plant import Plant, PlantError
from fmu.variables import BY_NAME, PARAMETERS

REPO = Path(__file__).resolve().parents[1]
GOLDEN_LOG = REPO / "tests" / "data" / "golden" / "paper-smc" / "bus.log"
GOLDEN_LINES = GOLDEN_LOG.read_text().splitlines()[:200]  # 20 samples
GOLDEN_FRAMES = list(can.LogReader(GOLDEN_LOG))[:200]
PAPER = tomllib.loads((REPO / "scenarios" / "paper.toml").read_text())
#: Reasons a log or a replay may give: read defects, codec rejections, sample-table notes.
KNOWN_REASONS = ({ReadDefect.CORRUPT_LINE, ReadDefect.READ_ERROR, ReadDefect.TRUNCATED}
                 | {r.value for r in RejectReason}
                 | {"duplicate_sample", "safe_stop_command", "orphan_answer",
                    "incomplete_inputs"}
                 | {f"incomplete_{kind.value}" for kind in SampleKind})  # fmt: skip
FUZZ = settings(max_examples=60, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                        HealthCheck.too_slow])  # fmt: skip


def one_line_error(error: CanloopError) -> str:
    text = str(error)
    assert text and "\n" not in text and "Traceback" not in text
    return text


# ---------------------------------------------------------------- TOML for the loader


def toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf") if math.isinf(
            value) else repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, list):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{json.dumps(k)} = {toml_value(v)}" for k, v in value.items()) + "}"
    raise TypeError(value)


def to_toml(document: dict[str, Any]) -> str:
    """A small TOML writer: scalars first, then one [table] (or [a.b]) per nested dict."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in document.items()
             if not isinstance(v, dict)]  # fmt: skip

    def tables(prefix: str, table: dict[str, Any]) -> None:
        lines.append(f"[{prefix}]")
        lines.extend(f"{json.dumps(k)} = {toml_value(v)}" for k, v in table.items()
                     if not isinstance(v, dict))  # fmt: skip
        for k, v in table.items():
            if isinstance(v, dict):
                tables(f"{prefix}.{json.dumps(k)}", v)

    for key, value in document.items():
        if isinstance(value, dict):
            tables(json.dumps(key), value)
    return "\n".join(lines) + "\n"


TEXT = st.text(st.characters(blacklist_categories=("Cs", "Cc")), max_size=12)
SCALARS = st.one_of(st.integers(-10**6, 10**6), st.floats(allow_nan=True, allow_infinity=True),
                    st.booleans(), TEXT)  # fmt: skip
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4),
                   st.lists(st.lists(st.floats(-200, 200), min_size=0, max_size=3), max_size=6),
                   st.dictionaries(TEXT, SCALARS, max_size=3))  # fmt: skip
FIELDS = [(None, k) for k in PAPER if not isinstance(PAPER[k], dict)] + [
    (section, key) for section, table in PAPER.items() if isinstance(table, dict) for key in table
] + [(None, "plausibility"), ("plausibility", "max_speed"), ("plausibility", "action"),
     ("gains", "lyapunov"), ("controller_options", "smc"), ("reference", "file")]  # fmt: skip


def check_scenario_file(path: Path) -> None:
    try:
        scenario = load_scenario(str(path))
        scenario.initial_pose()
        reference = scenario.build_reference()
    except CanloopError as error:
        assert one_line_error(error).startswith(str(path)), error
        return
    assert len(reference.t) > 0 and math.isfinite(scenario.ts)


@FUZZ
@given(text=st.text(max_size=300))
def test_loader_survives_any_text(tmp_path: Path, text: str) -> None:
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8", errors="surrogatepass")
    check_scenario_file(path)


@settings(max_examples=200, deadline=None,
          suppress_health_check=[HealthCheck.function_scoped_fixture])  # fmt: skip
@given(changes=st.lists(st.tuples(st.sampled_from(FIELDS), VALUES), min_size=1, max_size=3),
       drop=st.sets(st.sampled_from(sorted(PAPER)), max_size=2))  # fmt: skip
def test_loader_survives_any_field_value(
    tmp_path: Path, changes: list[tuple[tuple[str | None, str], Any]], drop: set[str]
) -> None:
    document = json.loads(json.dumps(PAPER))
    for key in drop:
        document.pop(key, None)
    for (section, key), value in changes:
        if section is None:
            document[key] = value
        else:
            table = document.setdefault(section, {})
            if not isinstance(table, dict):
                document[section] = table = {}
            table[key] = value
    text = to_toml(document)
    try:
        tomllib.loads(text)
    except tomllib.TOMLDecodeError:
        assume(False)  # our writer's limit (e.g. a key clash), not the loader's
    path = tmp_path / "fuzz.toml"
    path.write_text(text, encoding="utf-8")
    check_scenario_file(path)


# ---------------------------------------------------------------- log readers


def mutate(data: bytes, edits: list[tuple[int, int]], cut: int | None) -> bytes:
    out = bytearray(data)
    for position, value in edits:
        if out:
            out[position % len(out)] = value
    return bytes(out[:cut] if cut is not None else out)


def check_log(path: Path) -> None:
    try:
        log = read_log(path)
    except CanloopError as error:
        one_line_error(error)
        return
    assert set(log.defects) <= KNOWN_REASONS, log.defects
    for reason, examples in log.examples.items():
        assert log.defects[reason] >= len(examples) > 0 and all(examples)
    assert all(isinstance(m, can.Message) for m in log.frames)
    table = sample_table(log.frames)
    assert set(table.defects) <= KNOWN_REASONS, table.defects


def _written(tmp_path: Path, suffix: str) -> bytes:
    path = tmp_path / f"clean{suffix}"
    with can.Logger(str(path)) as writer:
        for msg in GOLDEN_FRAMES[:60]:
            writer.on_message_received(msg)
    return path.read_bytes()


@pytest.fixture(scope="module")
def clean_logs(tmp_path_factory: pytest.TempPathFactory) -> dict[str, bytes]:
    folder = tmp_path_factory.mktemp("logs")
    return {suffix: _written(folder, suffix) for suffix in (".log", ".asc", ".blf")}


@FUZZ
@given(suffix=st.sampled_from([".log", ".asc", ".blf"]),
       edits=st.lists(st.tuples(st.integers(0, 10**6), st.integers(0, 255)), max_size=8),
       cut=st.none() | st.integers(0, 4000))  # fmt: skip
def test_log_readers_survive_corruption(
    tmp_path: Path, clean_logs: dict[str, bytes], suffix: str, edits: list[tuple[int, int]],
    cut: int | None,
) -> None:
    path = tmp_path / f"fuzz{suffix}"
    path.write_bytes(mutate(clean_logs[suffix], edits, cut))
    check_log(path)


@FUZZ
@given(suffix=st.sampled_from([".log", ".asc", ".blf"]), data=st.binary(max_size=600))
def test_log_readers_survive_random_bytes(tmp_path: Path, suffix: str, data: bytes) -> None:
    path = tmp_path / f"random{suffix}"
    path.write_bytes(data)
    check_log(path)


# ---------------------------------------------------------------- replay engine


FRAME = st.builds(
    lambda i, ext, rtr, err, fd, dlc, data, t: can.Message(
        timestamp=t, arbitration_id=i if ext else i & 0x7FF, is_extended_id=ext,
        is_remote_frame=rtr, is_error_frame=err, is_fd=fd, dlc=dlc, data=data),
    st.sampled_from([0x080, 0x100, 0x110, 0x111, 0x112, 0x120, 0x121, 0x122, 0x300, 0x301])
    | st.integers(0, 0x1FFFFFFF),
    st.booleans(), st.booleans(), st.booleans(), st.booleans(), st.integers(0, 8),
    st.binary(min_size=0, max_size=8), st.floats(0, 1e4),
)  # fmt: skip


@FUZZ
@given(picks=st.lists(st.integers(0, len(GOLDEN_FRAMES) - 1), max_size=80),
       extra=st.lists(st.tuples(st.integers(0, 80), FRAME), max_size=10),
       ts=st.sampled_from([0.1, 0.05, 1e-3]))  # fmt: skip
def test_replay_engine_survives_any_frame_sequence(
    picks: list[int], extra: list[tuple[int, can.Message]], ts: float
) -> None:
    frames = [GOLDEN_FRAMES[i] for i in picks]  # dropped, repeated, reordered bench frames
    for position, frame in extra:  # plus garbage anywhere
        frames.insert(min(position, len(frames)), frame)
    recorded = sample_table(frames)
    law = make_controller("smc", wheelbase=1.794)
    offline = replay_offline(frames, law, ts)
    replayed = replayed_table(offline.frames)
    comparison = compare_tables(recorded, replayed)
    for table in (recorded, replayed):
        assert set(table.defects) <= KNOWN_REASONS, table.defects
        for reason, examples in table.examples.items():
            assert table.defects[reason] >= len(examples) > 0 and all(examples)
    assert comparison.compared >= 0
    assert all(isinstance(e, str) and e for e in offline.controller_errors)


# ---------------------------------------------------------------- FMU parameters


NAMES = st.sampled_from(sorted(BY_NAME)) | TEXT
PARAM_VALUES = st.one_of(st.floats(allow_nan=True, allow_infinity=True),
                         st.integers(-10**20, 10**20), st.booleans(), TEXT)  # fmt: skip


@settings(max_examples=80, deadline=None)
@given(params=st.dictionaries(NAMES, PARAM_VALUES, min_size=1, max_size=3))
def test_fmu_parameter_setting_rejects_with_a_reason(params: dict[str, Any]) -> None:
    try:
        plant = Plant(params)
    except PlantError as error:  # the FMU refused: its own log message is the reason
        assert "[error]" in one_line_error(error)
        return
    except (ValueError, CanloopError) as error:  # refused before the FMU: names the parameter
        text = str(error)
        assert text and "\n" not in text
        assert any(repr(name) in text for name in params), text
        return
    try:
        assert set(params) <= set(PARAMETERS)
        for _ in range(3):
            plant.set_command(0.1, 1.0)
            try:
                plant.do_step(0.1)
            except CanloopError as error:  # the FMU refused to step: its reason, one line
                one_line_error(error)
                break
    finally:
        plant.close()


# ---------------------------------------------------------------- fault specs


@FUZZ
@given(text=st.text(max_size=60))
def test_fault_spec_parser_accepts_or_says_why(text: str) -> None:
    try:
        specs = parse_faults(text)
    except ValueError as error:
        assert str(error) and "\n" not in str(error)
        return
    assert specs and all(isinstance(s, FaultSpec) for s in specs)
    assert parse_faults(";".join(s.text() for s in specs)) == specs
