"""Codec micro-benchmark: encode + decode of one full sample (all frames), the compiled codec
against cantools (the codec's oracle) in the same run.

    python benchmarks/bench_codec.py [--repeats 7] [--samples 2000]

One sample = the 11 frames of one step (BenchControl, 3 pose, 3 reference, ControlCommand,
ControllerSession, 2 diagnostics). Per sample:

- compiled: ``Codec.encode_*`` (domain values -> E2E-protected ``can.Message`` frames), then
  ``Codec.decode`` of each frame (format, id, length, CRC, range, alive counter -> ``Decoded``);
- cantools: the same signals through ``cantools``' ``Message.encode`` (strict range check),
  ``cantools.autosar.apply_profile2_crc``, ``can.Message``, then ``check_profile2_crc``,
  ``Message.decode`` and the strict range check of the decoded values (``codec.oracle``).

Also: the DBC quantisation of one sample (what ``sim --quantize`` does per step) both ways, and
the compiled codec with SecOC on (+3 authenticator PDUs, 3 AES-CMACs each way). Medians of
``--repeats`` timings of ``--samples`` samples; target (issue 14): <= 20 us per sample.
"""

from __future__ import annotations

import argparse
import statistics

import can
from cantools.autosar import check_profile2_crc
from timing import median_seconds

from can_bridge.codec import (
    Authenticator,
    Codec,
    ControlMode,
    Decoded,
    RunState,
    SampleKind,
    SecOCKey,
    oracle,
)
from can_bridge.session import AGE_SIGNAL, ID_SIGNAL, SESSION_MESSAGE, session_frames
from core.types import Command, ReferenceSample, VehiclePose
from dbc import e2e_data_id

TARGET_US = 20.0
POSE = VehiclePose(12.345, -4.567, 0.7, 2.5, 0.1, 0.05)
REFERENCE = ReferenceSample(12.3, -4.5, 0.69, 2.6, 0.11, 0.2, -0.1, 3.2)
COMMAND = Command(0.05, 2.4)
SESSION_ID = 0x5EC0_1D42
DIAGNOSTICS = {"xe": 0.01, "ye": 0.02, "theta_e": -0.001, "s1": 0.1, "s2": -0.2, "status": 3}


def compiled_sample(codec: Codec, receiver: Codec, k: int) -> int:
    """Encode and decode the 11 frames of sample k with the compiled codec."""
    c = k % 16
    frames = [codec.encode_bench_control(k, RunState.RUNNING, 0.1), *codec.encode_pose(POSE, c),
              *codec.encode_reference(REFERENCE, c),
              codec.encode_command(COMMAND, ControlMode.TRACKING, c),
              *session_frames(codec, SESSION_ID, k, c, k),
              *codec.encode_diagnostics(DIAGNOSTICS, c)]  # fmt: skip
    accepted = 0
    for frame in frames:
        accepted += receiver.decode(frame).__class__ is Decoded
    return accepted


def secured_sample(codec: Codec, receiver: Codec, k: int) -> int:
    """The same with SecOC: BenchControl, ControlCommand and ControllerSession each followed
    by their PDU."""
    c = k % 16
    bench = codec.encode_bench_control(k, RunState.RUNNING, 0.1)
    command = codec.encode_command(COMMAND, ControlMode.TRACKING, c)
    frames = [bench, *codec.secure(bench, k), *codec.encode_pose(POSE, c),
              *codec.encode_reference(REFERENCE, c), command, *codec.secure(command, k),
              *session_frames(codec, SESSION_ID, k, c, k),
              *codec.encode_diagnostics(DIAGNOSTICS, c)]  # fmt: skip
    accepted = 0
    for frame in frames:
        accepted += receiver.decode(frame).__class__ is Decoded
    return accepted


def signals_by_message(codec: Codec, k: int) -> list[tuple[object, dict[str, float]]]:
    """(cantools message, physical data signals) of every frame of sample k."""
    from can_bridge.codec.schema import SIGNAL_MAP

    fields = {
        SampleKind.POSE: {n: getattr(POSE, n) for n in SIGNAL_MAP[SampleKind.POSE]},
        SampleKind.REFERENCE: {n: getattr(REFERENCE, n) for n in SIGNAL_MAP[SampleKind.REFERENCE]},
        SampleKind.COMMAND: {"steering_angle": COMMAND.steering_angle, "speed": COMMAND.speed,
                             "mode": int(ControlMode.TRACKING)},
        SampleKind.DIAGNOSTICS: DIAGNOSTICS,
        SampleKind.BENCH: {"sample_index": k, "run_state": int(RunState.RUNNING),
                           "sample_period": 0.1},
    }  # fmt: skip
    out = []
    for kind in (SampleKind.BENCH, SampleKind.POSE, SampleKind.REFERENCE, SampleKind.COMMAND,
                 SampleKind.DIAGNOSTICS):  # fmt: skip
        for name in codec.messages_of(kind):
            signals = {signal: fields[kind][field] for field, (message, signal)
                       in SIGNAL_MAP[kind].items() if message == name}  # fmt: skip
            out.append((codec.message(name), signals))
        if kind is SampleKind.COMMAND:
            out.append((codec.message(SESSION_MESSAGE), {ID_SIGNAL: SESSION_ID, AGE_SIGNAL: k}))
    return out


def cantools_sample(plan: list[tuple[object, dict[str, float]]], k: int) -> int:
    """Encode and decode the same 11 frames with cantools only."""
    c = k % 16
    frames = [can.Message(arbitration_id=message.frame_id, is_extended_id=False,  # type: ignore
                          data=oracle.encode(message, signals, c))  # type: ignore[arg-type]
              for message, signals in plan]  # fmt: skip
    accepted = 0
    for frame, (message, _) in zip(frames, plan, strict=True):
        payload = bytes(frame.data)
        if not check_profile2_crc(payload, e2e_data_id(message)):  # type: ignore[arg-type]
            continue
        decoded = message.decode(payload, decode_choices=False)  # type: ignore[attr-defined]
        message.assert_signals_encodable(decoded, scaling=True)  # type: ignore[attr-defined]
        accepted += 1
    return accepted


def compiled_quantize(codec: Codec) -> None:
    codec.quantize_pose(POSE)
    codec.quantize_reference(REFERENCE)
    codec.quantize_command(COMMAND, saturate=True)
    codec.quantize_diagnostics(DIAGNOSTICS, saturate=True)


def cantools_quantize(plan: list[tuple[object, dict[str, float]]]) -> None:
    for message, signals in plan[1:]:  # what sim --quantize quantises: the sample kinds
        if message.name != SESSION_MESSAGE:  # type: ignore[attr-defined]
            oracle.decode(message, oracle.encode(message, signals, 0))  # type: ignore[arg-type]


def breakdown_us(codec: Codec, receiver: Codec, repeats: int) -> dict[str, float]:
    """Median us of each step one frame takes (VehiclePose, its 2 signals), alone: what a
    sample's 11 frames are made of, and the floor of each step in CPython."""
    import itertools
    import timeit

    from can_bridge.codec.frame import new_frame

    spec = codec.compiled("VehiclePose")
    frame = codec.encode_pose(POSE, 3)[0]
    payload = bytes(frame.data)
    tracker = receiver.tracker
    # in sequence, as on the bus: counters 0..15 over and over (each one the next expected)
    counters = itertools.cycle(range(16))
    frames = itertools.cycle([codec.encode_pose(POSE, c)[0] for c in range(16)])
    steps = {
        "generated encode: range, round, pack, CRC, bytes": lambda: spec.encode(12.345, -4.567, 3),
        "  of which the unrolled table CRC-8": lambda: spec.crc(payload),
        "can.Message built slot by slot (frame.py)": lambda: new_frame(0x110, 8, payload),
        "bytes(frame.data)": lambda: bytes(frame.data),
        "generated decode: unpack, scale, range, dict": lambda: spec.decode(payload),
        "alive-counter state machine (e2e.py)": lambda: tracker.check(0x110, next(counters)),
        "Decoded result object": lambda: Decoded("VehiclePose", 0x110, {}, 3, 0.0),
        "Codec.decode of the frame, whole (all the checks)": lambda: receiver.decode(next(frames)),
        "an empty Python function call (the interpreter's floor)": lambda: None,
    }  # fmt: skip
    number = 20000
    return {name: min(timeit.repeat(action, number=number, repeat=max(repeats, 3))) / number
            * 1e6 for name, action in steps.items()}  # fmt: skip


def per_sample_us(actions: dict[str, object], samples: int, repeats: int) -> dict[str, float]:
    """Median us per sample of each action; the variants interleaved within every repeat, so
    that a noisy spell of the shared machine hits all of them alike."""
    times: dict[str, list[float]] = {name: [] for name in actions}
    for _ in range(repeats):
        for name, action in actions.items():
            def run(action=action) -> None:
                for k in range(samples):
                    action(k)  # type: ignore[operator]

            times[name].append(median_seconds(run, 1) / samples * 1e6)
    return {name: statistics.median(values) for name, values in times.items()}


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=7)
    parser.add_argument("--samples", type=int, default=2000)
    args = parser.parse_args()
    if args.repeats < 1 or args.samples < 1:
        parser.error("--repeats and --samples must be >= 1")
    sender, receiver = Codec(), Codec()
    plan = signals_by_message(sender, 0)
    assert compiled_sample(Codec(), Codec(), 0) == cantools_sample(plan, 0) == len(plan) == 11
    key = SecOCKey(bytes(range(16)), "benchmark")
    secured_tx, secured_rx = Codec(authenticator=Authenticator(key)), Codec(
        authenticator=Authenticator(key))  # fmt: skip

    figures = per_sample_us({
        "compiled": lambda k: compiled_sample(sender, receiver, k),
        "cantools": lambda k: cantools_sample(plan, k),
        "secured": lambda k: secured_sample(secured_tx, secured_rx, k),
        "quantize_compiled": lambda k: compiled_quantize(sender),
        "quantize_cantools": lambda k: cantools_quantize(plan),
    }, args.samples, args.repeats)  # fmt: skip
    fast, slow, secured = figures["compiled"], figures["cantools"], figures["secured"]
    q_fast, q_slow = figures["quantize_compiled"], figures["quantize_cantools"]
    verdict = "meets" if fast <= TARGET_US else "MISSES"
    print(f"codec, one full sample ({len(plan)} frames), median of {args.repeats} x "
          f"{args.samples} samples, us per sample")
    print(f"  encode + decode, compiled   {fast:8.1f} us   cantools {slow:8.1f} us   "
          f"ratio {slow / fast:5.1f}x   target <= {TARGET_US:g} us: {verdict}")
    print(f"  ... with SecOC (+3 PDUs)    {secured:8.1f} us   ({secured - fast:+.1f} us for 3 "
          "CMACs each way)")
    print(f"  quantize (sim --quantize)   {q_fast:8.1f} us   cantools {q_slow:8.1f} us   "
          f"ratio {q_slow / q_fast:5.1f}x")
    print("one frame step by step (VehiclePose, best of the repeats), us:")
    for name, us in breakdown_us(sender, Codec(), args.repeats).items():
        print(f"  {name:<58} {us:6.2f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
