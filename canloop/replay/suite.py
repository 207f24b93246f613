"""Replay suites: ``canloop replay`` over several logs or folders in one call, in the manner of
openpilot's process replay -- a line per log, JUnit XML for CI, an HTML report for people,
``--ignore-signal``, per-signal tolerances, and ``--update-golden`` to re-record on purpose.

One log alone keeps the detailed summary of ``canloop.replay.report.summary_lines``.
"""

from __future__ import annotations

import argparse
import html
import json
import math
import os
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import can

from can_bridge.codec import Authenticator, Codec, SecOCKey
from can_bridge.codec.secoc import KEY_ENV
from canloop.options import resolve_auth
from core.errors import CanloopError
from core.interrupts import terminate_as_interrupt
from core.runlog import BUS_LOG_SUFFIXES, write_json, write_text_atomic

VERDICTS = {0: "PASS", 1: "FAIL", 2: "UNTRUSTWORTHY"}


@dataclass
class LogOutcome:
    """One log of a suite: its result (None if it could not be replayed) and warnings."""

    log: Path
    code: int
    result: object | None = None  # ReplayResult
    error: str | None = None
    warnings: list[str] = field(default_factory=list)
    config: dict | None = None

    def line(self, allowed: frozenset[str]) -> str:
        """'PASS   tests/data/golden/paper-smc/bus.log  40/40 samples match'."""
        verdict = VERDICTS[self.code]
        if self.result is None:
            return f"{verdict:<13} {self.log}  {self.error}"
        c = self.result.comparison  # type: ignore[attr-defined]
        from canloop.replay.compare import Outcome
        from canloop.replay.report import describe_divergence, untrusted_message

        text = (f"{verdict:<13} {self.log}  {c.counts[Outcome.MATCH]}/{c.compared} samples "
                f"match ({c.mode})")  # fmt: skip
        if self.code == 1 and c.first_divergence is not None:
            text += "; first divergence: " + describe_divergence(c.first_divergence)
        elif self.code == 2:
            text += "; " + untrusted_message(self.result, allowed).split(": ", 1)[-1]  # type: ignore[arg-type]
        return text


def find_logs(paths: list[Path]) -> list[Path]:
    """Files as given; folders searched (recursively) for bus logs of a replayable suffix."""
    found: list[Path] = []
    for path in paths:
        if path.is_dir():
            logs = sorted(p for p in path.rglob("*")
                          if p.is_file() and p.suffix.lower() in BUS_LOG_SUFFIXES
                          and not p.name.startswith("."))  # fmt: skip
            if not logs:
                raise CanloopError(f"{path}: no bus log ({', '.join(BUS_LOG_SUFFIXES)}) in it")
            found += logs
        elif path.is_file():
            found.append(path)
        else:
            raise CanloopError(f"{path}: no such log file or folder")
    unique = list(dict.fromkeys(found))
    return unique


def _check_ignored(codec: Codec, names: list[str]) -> frozenset[str]:
    from canloop.replay.compare import comparable_signals

    valid = comparable_signals(codec)
    for name in names:
        if name not in valid:
            raise CanloopError(f"--ignore-signal {name}: not an answer signal; valid: "
                               + ", ".join(valid))
    return frozenset(names)


def _dbc_warning(args: argparse.Namespace, log: Path) -> str | None:
    """A warning when the recording's run.json names another DBC than this build's."""
    from canloop.commands.replay import _load_run_json
    from canloop.provenance import dbc_sha256

    run, _ = _load_run_json(args, log)
    provenance = run.get("provenance")
    recorded = provenance.get("dbc_sha256") if isinstance(provenance, dict) else None
    if isinstance(recorded, str) and recorded != dbc_sha256():
        return (f"{log}: recorded with another DBC (sha256 {recorded[:12]}..., this build "
                f"{dbc_sha256()[:12]}...): frame layouts may differ")
    return None


def replay_one(args: argparse.Namespace, log_path: Path, codec: Codec,
               tolerances: dict[str, float] | None, ignore: frozenset[str],
               key: SecOCKey | None = None,
               ) -> tuple[object, dict, list[can.Message]]:  # fmt: skip
    """(ReplayResult, controller config, replayed frames) of one log; with ``key`` the
    recorded and replayed SecOC authenticators are verified (docs/can.md)."""
    from can_bridge.bus import open_bus, resolve_bus_config
    from can_bridge.logs import read_log
    from can_bridge.sample_table import replayed_table, sample_table
    from canloop.commands.replay import _authentication, _bus_spec, resolve_config
    from canloop.replay.compare import compare_tables
    from canloop.replay.driver import replay_offline, replay_onto
    from canloop.replay.report import ReplayResult
    from controllers.registry import make_controller

    log = read_log(log_path)
    recorded_codec = Codec(authenticator=None if key is None else Authenticator(key))
    recorded = sample_table(log.frames, recorded_codec)
    authentication = _authentication(recorded_codec, key is not None)
    target, controller_errors = "offline", []
    if args.onto is None:
        config, what_if = resolve_config(args, recorded.sample_period, log_path)
        try:
            controller = make_controller(config["law"], wheelbase=config["wheelbase"],
                                         gains=config["gains"], options=config["options"])
        except (ValueError, TypeError) as error:
            raise CanloopError(f"controller ({config['source']}): {error}") from None
        offline = replay_offline(log.frames, controller, config["ts"],
                                 None if key is None else Authenticator(key))  # fmt: skip
        replayed_frames, controller_errors = offline.frames, offline.controller_errors
    else:
        interface, channel = resolve_bus_config(*_bus_spec(args.onto))
        target, what_if = f"{interface}:{channel}", False
        ts = args.ts or recorded.sample_period or 0.1
        config = {"law": "live controller", "source": f"process on {target}", "ts": ts}
        player = open_bus(interface, channel)
        try:
            capture = open_bus(interface, channel)
            try:
                replayed_frames = replay_onto(log.frames, player, capture, speed=args.speed)
            finally:
                capture.shutdown()
        finally:
            player.shutdown()
    replayed = replayed_table(replayed_frames, None if key is None else Authenticator(key))
    result = ReplayResult(
        log=log, recorded=recorded, replayed=replayed,
        comparison=compare_tables(recorded, replayed, tolerances, codec, ignore),
        config=config, ts=float(config["ts"]), what_if=what_if, target=target,
        controller_errors=controller_errors, authentication=authentication,
    )  # fmt: skip
    return result, config, replayed_frames


def update_golden(args: argparse.Namespace, log_path: Path, config: dict,
                  frames: list[can.Message]) -> None:  # fmt: skip
    """Rewrite ``log_path`` with the replayed answers (inputs unchanged, open loop, as
    openpilot's process replay updates its references) and its run.json's controller."""
    from can_bridge.recorder import plant_frame_ids
    from canloop.commands.replay import _load_run_json

    tx = plant_frame_ids()
    channel = next((m.channel for m in frames if m.channel is not None), "vcan0")
    tmp = log_path.with_name(f".{log_path.stem}.update{log_path.suffix}")
    writer = can.Logger(str(tmp))
    try:
        for msg in frames:
            copy = can.Message(timestamp=msg.timestamp, arbitration_id=msg.arbitration_id,
                               is_extended_id=msg.is_extended_id, dlc=msg.dlc, data=msg.data,
                               is_fd=msg.is_fd, is_rx=msg.arbitration_id not in tx,
                               channel=msg.channel if msg.channel is not None else channel)
            writer.on_message_received(copy)
    finally:
        writer.stop()
    tmp.replace(log_path)
    run, path = _load_run_json(args, log_path)
    if path is not None:
        run.update(law=config["law"], gains=config["gains"],
                   controller_options=config["options"])  # fmt: skip
        run.setdefault("plant_parameters", {})["wheelbase"] = config["wheelbase"]
        write_json(path, run)


def write_junit(path: Path, outcomes: list[LogOutcome], allowed: frozenset[str]) -> None:
    """JUnit XML: one testsuite, one testcase per log (failure: diverges; error: untrusted)."""
    from canloop.replay.report import summary_lines

    suite = ET.Element("testsuite", name="canloop replay", tests=str(len(outcomes)),
                       failures=str(sum(o.code == 1 for o in outcomes)),
                       errors=str(sum(o.code == 2 for o in outcomes)))  # fmt: skip
    for outcome in outcomes:
        case = ET.SubElement(suite, "testcase", classname="replay." + (
            outcome.log.parent.name or "logs"), name=str(outcome.log))
        line = outcome.line(allowed)
        if outcome.code == 1:
            ET.SubElement(case, "failure", message=line, type="divergence").text = line
        elif outcome.code == 2:
            ET.SubElement(case, "error", message=line, type="untrusted").text = line
        details = (summary_lines(outcome.result, allowed) if outcome.result is not None  # type: ignore[arg-type]
                   else [line])  # fmt: skip
        ET.SubElement(case, "system-out").text = "\n".join([*outcome.warnings, *details])
    ET.indent(suite)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        write_text_atomic(path, '<?xml version="1.0" encoding="UTF-8"?>\n'
                          + ET.tostring(suite, encoding="unicode") + "\n")
    except OSError as error:
        raise CanloopError(f"cannot write --junit {path}: {error.strerror or error}") from None


def write_html(path: Path, outcomes: list[LogOutcome], allowed: frozenset[str]) -> list[Path]:
    """The suite as one HTML page with each replayed log's command plot beside it."""
    from canloop.html_report import _STYLE
    from canloop.replay.report import plot_commands

    path.parent.mkdir(parents=True, exist_ok=True)
    written = [path]
    rows, sections = [], []
    for i, outcome in enumerate(outcomes):
        verdict = VERDICTS[outcome.code]
        cls = "" if outcome.code == 0 else ' class="warn"'
        rows.append(f"<tr><td{cls}>{verdict}</td><td><a href='#log{i}'>"
                    f"{html.escape(str(outcome.log))}</a></td>"
                    f"<td>{html.escape(outcome.line(allowed).split('  ', 1)[-1])}</td></tr>")
        body = "".join(f"<p class='warn'>{html.escape(w)}</p>" for w in outcome.warnings)
        if outcome.result is not None:
            from canloop.replay.report import summary_lines

            png = path.with_name(f"{path.stem}-{i}.png")
            plot_commands(outcome.result, png)  # type: ignore[arg-type]
            written.append(png)
            body += ("<pre>" + html.escape("\n".join(summary_lines(outcome.result, allowed)))  # type: ignore[arg-type]
                     + f"</pre><img src='{png.name}' alt='commands of log {i}'>")
        sections.append(f"<h2 id='log{i}'>{html.escape(str(outcome.log))}: {verdict}</h2>"
                        + body)
    passed = sum(o.code == 0 for o in outcomes)
    page = (f"<!DOCTYPE html><html lang='en'><head><meta charset='utf-8'><title>canloop replay"
            f"</title><style>{_STYLE}</style></head><body data-logs='{len(outcomes)}' "
            f"data-passed='{passed}'><h1>canloop replay: {passed} of {len(outcomes)} logs "
            f"pass</h1><table><tr><th>verdict</th><th>log</th><th>summary</th></tr>"
            + "".join(rows) + "</table>" + "".join(sections) + "</body></html>\n")
    write_text_atomic(path, page)
    return written


def _json_outcome(outcome: LogOutcome, allowed: frozenset[str]) -> dict:
    from canloop.replay.report import report_data

    data: dict = {"log": str(outcome.log), "exit_code": outcome.code,
                  "verdict": VERDICTS[outcome.code], "warnings": outcome.warnings}
    if outcome.result is not None:
        full = report_data(outcome.result, allowed)  # type: ignore[arg-type]
        data.update({k: full[k] for k in ("controller", "comparison", "counts",
                                          "first_divergence", "defects", "untrusted",
                                          "max_abs_differences")})  # fmt: skip
    else:
        data["error"] = outcome.error
    return data


def run_suite(args: argparse.Namespace) -> int:
    """The ``canloop replay`` command (see canloop.commands.replay)."""
    from canloop.commands.replay import _tolerances
    from canloop.progress import enabled, items
    from canloop.replay.compare import resolve_tolerances
    from canloop.replay.report import (
        DEFAULT_ALLOWED,
        known_reasons,
        summary_lines,
        untrusted_message,
        write_report,
    )

    if not (math.isfinite(args.speed) and args.speed > 0):
        raise CanloopError("--speed must be a positive number")
    unknown = [reason for reason in args.allow if reason not in known_reasons()]
    if unknown:
        raise CanloopError(f"--allow {unknown[0]}: not a defect reason; valid: "
                           + ", ".join(known_reasons()))
    logs = find_logs(args.logs)
    single = len(logs) == 1 and args.logs[0].is_file()
    suffix = args.report.suffix.lower() if args.report is not None else None
    if suffix is not None and suffix not in (".md", ".json", ".html"):
        raise CanloopError(f"--report {args.report}: use a .md, .json or .html file name")
    if suffix in (".md", ".json") and not single:
        raise CanloopError(f"--report {args.report}: .md/.json are for one log; use .html")
    for option, given in (("--run-json", args.run_json), ("--onto", args.onto)):
        if given is not None and not single:
            raise CanloopError(f"{option} is for one log; {len(logs)} given")
    for option, target in (("--junit", args.junit), ("--report", args.report)):
        if target is not None and target.is_dir():
            raise CanloopError(f"{option} {target}: is a folder; give a file name")
    if args.update_golden and args.onto is not None:
        raise CanloopError("--update-golden re-records offline; it cannot be used with --onto")
    codec = Codec()
    key = resolve_auth(args.auth, args.key_file,
                       default_on=args.key_file is not None or KEY_ENV in os.environ)  # fmt: skip
    try:
        tolerances = _tolerances(args.tolerance)
        if tolerances is not None:
            tolerances = resolve_tolerances(codec, tolerances)
    except ValueError as error:
        raise CanloopError(str(error)) from None
    ignore = _check_ignored(codec, args.ignore_signal)
    allowed = frozenset(DEFAULT_ALLOWED | set(args.allow))
    outcomes: list[LogOutcome] = []
    with terminate_as_interrupt():
        for log in items(logs, "replay", enabled(args.quiet) and not single):
            outcome = LogOutcome(log, 2)
            warning = _dbc_warning(args, log)
            if warning:
                outcome.warnings.append(warning)
                print(f"canloop: warning: {warning}", file=sys.stderr)
            try:
                result, config, frames = replay_one(args, log, codec, tolerances, ignore, key)
            except CanloopError as error:
                if single:
                    raise
                outcome.error = str(error).splitlines()[0]
                outcomes.append(outcome)
                continue
            outcome.result, outcome.config = result, config
            outcome.code = result.exit_code(allowed)  # type: ignore[attr-defined]
            if args.update_golden and outcome.code != 2:
                update_golden(args, log, config, frames)
                outcome.warnings.append(f"{log}: answers re-recorded (--update-golden)")
            outcomes.append(outcome)
    code = max(o.code for o in outcomes)
    if args.json:
        print(json.dumps({"command": "replay", "exit_code": code,
                          "logs": [_json_outcome(o, allowed) for o in outcomes]}, indent=2))
    elif single and outcomes[0].result is not None:
        if not args.quiet:
            print("\n".join(summary_lines(outcomes[0].result, allowed)))  # type: ignore[arg-type]
    else:
        for outcome in outcomes:
            print(outcome.line(allowed))
        print(f"replay suite: {sum(o.code == 0 for o in outcomes)} passed, "
              f"{sum(o.code == 1 for o in outcomes)} failed, "
              f"{sum(o.code == 2 for o in outcomes)} untrustworthy of {len(outcomes)} logs")
    if args.update_golden and not args.json:
        for outcome in outcomes:
            if outcome.code != 2:
                print(f"updated golden: {outcome.log}")
    if args.junit is not None:
        write_junit(args.junit, outcomes, allowed)
        if not args.json and not args.quiet:
            print(f"junit: {args.junit}")
    if args.report is not None:
        try:
            if suffix == ".html":
                written = write_html(args.report, outcomes, allowed)
            else:
                written = write_report(args.report, outcomes[0].result, allowed)  # type: ignore[arg-type]
        except OSError as error:
            raise CanloopError(f"cannot write report {args.report}: {error}") from None
        if not args.json and not args.quiet:
            print("report: " + ", ".join(str(p) for p in written))
    if code == 2:
        bad = [o for o in outcomes if o.code == 2]
        first = bad[0]
        reason = (untrusted_message(first.result, allowed) if first.result is not None  # type: ignore[arg-type]
                  else first.error)  # fmt: skip
        if single:
            raise CanloopError(reason)
        raise CanloopError(f"{len(bad)} of {len(outcomes)} logs cannot be trusted; first: "
                           f"{reason}")
    return 0 if args.update_golden else code
