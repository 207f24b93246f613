"""The CAN bench with SecOC on (virtual bus, lockstep): the same trajectory bit for bit as
without, every authenticator PDU in the log, and a command forged from the public DBC with a
valid E2E CRC and counter is rejected (counted as ``mac``) and never applied (issue 12)."""

from __future__ import annotations

from pathlib import Path

import can
import numpy as np
import pytest

from can_bridge.bus import open_bus
from can_bridge.codec import (
    Authenticator,
    Codec,
    ControlMode,
    Decoded,
    RejectReason,
    SecOCKey,
    Skipped,
)
from can_bridge.codec.secoc import KEY_ENV
from canloop.bench import BenchOptions, run_bench
from canloop.scenarios import load_scenario
from core.errors import CanloopError
from core.types import Command
from fmu.plant import Plant

KEY = SecOCKey(bytes.fromhex("000102030405060708090a0b0c0d0e0f"), "test")
STEPS = 40


def test_authenticated_run_equals_the_unauthenticated_one(tmp_path: Path) -> None:
    scenario = load_scenario("paper")
    plain = run_bench(scenario, "smc", BenchOptions(log_path=tmp_path / "plain.log"),
                      steps=STEPS)  # fmt: skip
    secured = run_bench(scenario, "smc", BenchOptions(log_path=tmp_path / "auth.log", key=KEY),
                        steps=STEPS)  # fmt: skip
    assert secured.auth == "on" and plain.auth == "off"
    assert secured.gateway.missed_commands == 0 and not any(secured.plant_rejections.values())
    assert secured.controller_rejections is not None
    assert not any(secured.controller_rejections.values())
    for name, column in plain.run.columns.items():
        np.testing.assert_array_equal(secured.run.columns[name], column, err_msg=name)
    frames = list(can.LogReader(tmp_path / "auth.log"))
    names = [Codec().db.get_message_by_frame_id(f.arbitration_id).name for f in frames]
    assert names.count("ControlCommandAuth") == STEPS
    assert names.count("BenchControlAuth") == STEPS + 1  # and the FINISHED frame's
    assert names.count("ControllerSessionAuth") == STEPS
    assert len(frames) == len(list(can.LogReader(tmp_path / "plain.log"))) + 3 * STEPS + 1
    # the log verifies with the key, frame by frame, as the plant and the controller did
    verifier = Codec(authenticator=Authenticator(KEY))
    results = [verifier.decode(frame) for frame in frames]
    assert not verifier.rejections.total()
    assert sum(isinstance(r, Decoded) and r.message_name == "ControlCommand"
               for r in results) == STEPS  # fmt: skip
    assert all(isinstance(r, Decoded | Skipped) for r in results)


class _Forger(Plant):
    """A plant that injects, before each step from sample 5 on, a ControlCommand built from
    the public DBC -- valid CRC, the next counter, 29 m/s -- and a guessed authenticator."""

    bus: can.BusABC
    calls = 0

    def do_step(self, dt: float) -> None:
        k = type(self).calls
        if k >= 5:
            forger = Codec(authenticator=Authenticator(SecOCKey(bytes(16), "attacker")))
            frame = forger.encode_command(Command(0.3, 29.0), ControlMode.TRACKING, (k + 1) % 16)
            for out in (frame, *forger.secure(frame, k + 1)):
                type(self).bus.send(out)
        type(self).calls += 1
        super().do_step(dt)


def test_a_forged_command_is_never_applied_and_costs_no_real_command(tmp_path: Path) -> None:
    channel = "test-forgery"
    injector = open_bus("virtual", channel)
    _Forger.bus, _Forger.calls = injector, 0
    scenario = load_scenario("paper")
    try:
        attacked = run_bench(scenario, "lyapunov", BenchOptions(
            channel=channel, log_path=tmp_path / "bus.log", key=KEY), steps=STEPS,
            plant_factory=lambda p: _Forger(p))  # fmt: skip
    finally:
        injector.shutdown()
    clean = run_bench(scenario, "lyapunov", BenchOptions(log_path=tmp_path / "clean.log"),
                      steps=STEPS)  # fmt: skip
    forged = STEPS - 1 - 5  # injected in steps 5..STEPS-2 (the last one after the last drain)
    assert attacked.plant_rejections[RejectReason.MAC.value] == forged
    assert attacked.gateway.missed_commands == 0 and attacked.gateway.safe_stop_at is None
    np.testing.assert_array_equal(attacked.run.columns["speed_cmd"], clean.run.columns["speed_cmd"])
    np.testing.assert_array_equal(attacked.run.columns["x_true"], clean.run.columns["x_true"])


def test_auth_on_needs_a_key(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(KEY_ENV, raising=False)
    with pytest.raises(CanloopError, match="no SecOC key"):
        run_bench(load_scenario("paper"), "lyapunov",
                  BenchOptions(log_path=tmp_path / "bus.log", auth="on"), steps=3)  # fmt: skip
    key_file = tmp_path / "key.hex"
    key_file.write_text(KEY.value.hex())
    result = run_bench(load_scenario("paper"), "lyapunov", BenchOptions(
        log_path=tmp_path / "bus.log", auth="on", key_file=key_file), steps=3)  # fmt: skip
    assert result.auth == "on" and result.summary()["auth"] == "on"
