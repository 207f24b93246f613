"""canloop tune: deterministic for a seed (tiny budget), never worse than the defaults on its
tuning set, and its gains file works as --gains FILE."""

from __future__ import annotations

from pathlib import Path

import pytest

from canloop.cli import main
from canloop.gains_file import read_gains_file
from canloop.tune import CostWeights, TuneSpec, tune
from core.errors import CanloopError

TINY = dict(law="lyapunov", scenarios=["paper"], parameters=["k2", "k3"], steps=40,
            bounds={"k2": (0.3, 3.0), "k3": (1.0, 6.0)}, maxiter=1, popsize=2)  # fmt: skip


def test_tuning_is_deterministic_and_not_worse_than_the_defaults() -> None:
    first, second = tune(TuneSpec(**TINY, seed=3)), tune(TuneSpec(**TINY, seed=3))
    assert first.gains == second.gains and first.cost == second.cost
    assert first.cost <= first.default_cost
    assert first.evaluations > 2 * 2  # initial population (popsize x 2 parameters) and more


def test_cost_penalises_failed_and_unstable_runs() -> None:
    from canloop.evaluate import Evaluation, RunSpec

    weights = CostWeights()
    spec = RunSpec(scenario="paper", law="lyapunov")
    ok = Evaluation(spec, "ok", {"max_lateral_error": 0.02, "rms_lateral_error": 0.01,
                                 "rms_steering_rate": 0.1}, None, 0.0, 10)  # fmt: skip
    assert weights.cost(ok) == pytest.approx(0.02 + 0.01 + 0.001)
    wide = Evaluation(spec, "ok", {**ok.metrics, "max_lateral_error": 0.8}, None, 0.0, 10)
    assert weights.cost(wide) > weights.stability
    failed = Evaluation(spec, "failed", ok.metrics, "boom", 0.0, 3)
    assert weights.cost(failed) > weights.cost(wide)


def test_tune_cli_writes_a_gains_file_usable_everywhere(tmp_path: Path,
                                                        capsys: pytest.CaptureFixture) -> None:
    out = tmp_path / "gains.toml"
    argv = ["tune", "--law", "lyapunov", "--scenario", "paper", "--steps", "30", "--tune",
            "k2", "--maxiter", "1", "--popsize", "2", "-o", str(out)]
    assert main(argv) == 0
    law, gains, options = read_gains_file(out)
    assert law == "lyapunov" and set(gains) == {"k2"} and options == {}
    capsys.readouterr()
    assert main(["sim", "--scenario", "paper", "--gains", str(out), "--steps", "5",
                 "--no-plots", "-o", str(tmp_path / "run")]) == 0  # fmt: skip
    assert main(["sim", "--scenario", "paper", "--law", "smc", "--gains", str(out),
                 "--steps", "5"]) == 2  # fmt: skip
    assert "is for law 'lyapunov', not 'smc'" in capsys.readouterr().err


def test_unknown_tuning_parameter_is_a_one_line_error(capsys: pytest.CaptureFixture) -> None:
    with pytest.raises(CanloopError, match="'k9' is not a gain or numeric option"):
        tune(TuneSpec(**{**TINY, "parameters": ["k9"], "bounds": {"k9": (1.0, 2.0)}}))
    assert main(["tune", "--law", "lyapunov", "--scenario", "paper", "--tune", "k9", "-o",
                 "/tmp/unused-gains.toml"]) == 2  # fmt: skip
    assert "'k9' is not a gain" in capsys.readouterr().err
