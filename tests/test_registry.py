"""The registry of run kinds (issue 16): the CLI, the sweep and the bench dispatch from it; an option a kind does
not take is refused naming the kinds that take it; every option given acts and is recorded in config.json."""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np
import pandas as pd
import pytest

from gaitlab.cli import main
from gaitlab.errors import InputError
from gaitlab.experiments import registry
from gaitlab.experiments.options import LockedReplayOptions, ReplayOptions, StandOptions, StudyOptions, WalkOptions
from gaitlab.experiments.runner import RUNS_ROOT, RunResult
from gaitlab.jsonable import to_jsonable
from gaitlab.output.rundir import RunDir
from gaitlab.model import ACTUATED_JOINTS
from gaitlab.sim.params import Servo, SimParams, torque_limits_nm


@dataclass(frozen=True)
class DummyOptions:
    duration_s: float = 1.0
    flavour: str = "plain"
    params: SimParams | None = None


CALLS: list = []


def _dummy_run(options, *, out=None, runs_root=RUNS_ROOT):
    CALLS.append(options)
    run = RunDir.create(runs_root, "dummy", out)
    run.write_json("config.json", {"experiment": "dummy", "options": to_jsonable(options)})
    metrics = {"experiment": "dummy", "duration_s": options.duration_s}
    run.finish("ok", metrics)
    return RunResult(run.root, "ok", {**metrics, "status": "ok"})


@pytest.fixture
def dummy_kind():
    CALLS.clear()
    kind = registry.register(registry.RunKind("dummy", "a kind that only writes its run directory", DummyOptions,
                                              _dummy_run,
                                              bench_options=lambda strides: DummyOptions(duration_s=strides)))
    yield kind
    registry.unregister("dummy")


def test_the_builtin_kinds_and_their_options_types():
    kinds = {k.name: k.options_type for k in registry.run_kinds()}
    assert kinds == {"stand": StandOptions, "experiment-1": WalkOptions, "experiment-2": ReplayOptions,
                     "experiment-3": LockedReplayOptions, "study": StudyOptions}
    assert registry.kinds_taking("steps") == ("experiment-1",)
    assert registry.kinds_taking("trial_path") == ("experiment-2", "experiment-3")
    assert registry.kinds_taking("lock") == ("experiment-3",)
    with pytest.raises(InputError, match="unknown run kind 'nope': choose one of stand, experiment-1"):
        registry.run_kind("nope")


def test_an_option_a_kind_does_not_take_is_refused_by_name():
    with pytest.raises(InputError, match="steps is an option of experiment-1; experiment-2 does not take it"):
        registry.options_for("experiment-2", steps=5)
    with pytest.raises(InputError, match="trial_path is an option of experiment-2, experiment-3; experiment-1"):
        registry.options_for("experiment-1", trial_path="x.mot")
    with pytest.raises(InputError, match="is not an option of any run kind"):
        registry.options_for("stand", speed_m_s=1.0)
    from gaitlab.experiments import experiment_2
    with pytest.raises(InputError, match="steps is an option of experiment-1"):
        experiment_2(steps=5)  # the Python API refuses it too, before anything runs


@pytest.mark.parametrize("argv, message", [
    (["experiment", "1", "--trial", "x.mot"], "--trial is an option of experiment-2, experiment-3; experiment-1 "
                                                "does not take it"),
    (["experiment", "2", "--steps", "5"], "--steps is an option of experiment-1; experiment-2 does not take it"),
    (["experiment", "2", "--steps", "5", "--pattern", "lipm"], "--steps is an option of experiment-1"),
    (["experiment", "2", "--lock", "knee"], "--lock is an option of experiment-3; experiment-2 does not take it"),
    (["stand", "--strides", "3"], "--strides is an option of experiment-2, experiment-3; stand does not take it"),
    (["run", "experiment-1", "--lock", "knee", "--strides", "3"], "is an option of experiment-"),
])
def test_the_cli_refuses_options_of_other_kinds_in_one_line(argv, message, capsys, tmp_path):
    code = main([*argv, "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and err.count("\n") == 1 and message in err
    assert not (tmp_path / "run").exists()  # nothing was made


def test_a_new_kind_appears_in_the_cli_the_sweep_and_the_bench(dummy_kind, tmp_path, capsys):
    from gaitlab.tools import bench, sweep, sweep_config
    # CLI: `gaitlab run dummy` takes the dummy's option and refuses the others
    assert main(["run", "dummy", "--duration", "2.5", "--out", str(tmp_path / "cli")]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == str(tmp_path / "cli")
    assert CALLS[-1] == DummyOptions(duration_s=2.5)
    assert json.loads((tmp_path / "cli" / "config.json").read_text())["options"]["duration_s"] == 2.5
    assert main(["run", "dummy", "--steps", "3"]) == 2
    assert "--steps is an option of experiment-1; dummy does not take it" in capsys.readouterr().err
    # sweep: `kind = "dummy"` with a grid over its own option, run through the sweep's worker function
    config = tmp_path / "dummy.toml"
    config.write_text('kind = "dummy"\nduration_s = 1.5\n[grid]\nflavour = ["plain", "spicy"]\n')
    runs = sweep_config.expand(sweep_config.load_config(config), tmp_path)
    assert [r["kind"] for r in runs] == ["dummy", "dummy"]
    metrics = sweep.run_one(runs[1], str(tmp_path / "swept"))
    assert metrics["status"] == "ok" and CALLS[-1] == DummyOptions(duration_s=1.5, flavour="spicy")
    # bench: measured among the others, through its own short run
    assert "dummy" in bench.benched_kinds() and "stand" not in bench.benched_kinds()
    result, _, stages = bench._call_experiment("dummy", tmp_path / "benched", 2)
    assert result.status == "ok" and CALLS[-1] == DummyOptions(duration_s=2)
    assert set(stages) <= {"load", "plan", "simulate", "analyse", "write"} and "load" in stages  # its claim's stage


def test_experiment_1_servo_motor_acts_and_is_recorded(tmp_path, capsys, no_figures):
    out = tmp_path / "motor"
    code = main(["experiment", "1", "--steps", "4", "--servo", "motor", "--out", str(out)])
    assert code in (0, 1)  # a fall is a result of the thesis's angles-only walk, not an error
    config = json.loads((out / "config.json").read_text())
    assert config["sim"]["servo"] == "motor" and config["options"]["params"]["servo"] == "motor"
    assert config["options"]["steps"] == 4
    assert config["balance"] is None  # the stabilizer belongs to the impedance walk
    metrics = json.loads((out / "metrics.json").read_text())
    # It walked on the motor (measured: 4.5 s, all 4 steps, before the trunk tilted past 20°).
    assert metrics["status"] in ("ok", "fell") and metrics["sim"]["steps"] > 2000
    assert "feedforward_peak_abs_nm" not in metrics["walk"]  # no feed-forward on the motor
    # The motor acted within its clamp (measured: both knees at their 300 N·m), and the legs carried the body:
    # the feet's total normal force over the first 2 s is the body weight within 2 % (measured 1.000).
    table = pd.read_parquet(out / "signals.parquet")
    torques_nm = table[[f"torque_{j}_nm" for j in ACTUATED_JOINTS]].to_numpy()
    assert (np.abs(torques_nm) <= torque_limits_nm(SimParams(servo="motor")) * (1 + 1e-9)).all()
    assert np.abs(torques_nm).max() > 0.5 * SimParams().torque_limit_nm
    weight_n = metrics["analysis"]["body_weight_n"]
    assert table["total_normal_force_n"].iloc[:2000].mean() == pytest.approx(weight_n, rel=0.02)


def test_the_analysis_parameters_reach_the_analysis(tmp_path, no_figures):
    from gaitlab.analysis.params import AnalysisParams
    result = registry.run("stand", duration_s=1.0, analysis=AnalysisParams(derivative="central"), out=tmp_path / "s")
    assert result.status == "ok"
    assert result.metrics["analysis"]["momentum_derivative"] == "central"
    config = json.loads((tmp_path / "s" / "config.json").read_text())
    assert config["options"]["analysis"]["derivative"] == "central"


def test_options_are_checked_by_type_before_anything_runs():
    with pytest.raises(InputError, match="strides 0"):
        ReplayOptions(strides=0)
    with pytest.raises(InputError, match="allow_missing 'false'"):
        ReplayOptions(allow_missing="false")
    with pytest.raises(InputError, match="not both"):
        ReplayOptions(strides=2, duration_s=1.0)
    with pytest.raises(InputError, match="unknown joint 'knee_flex'"):
        LockedReplayOptions(lock=("knee_flex",))
    with pytest.raises(InputError, match="--pattern"):
        WalkOptions(pattern="zigzag")
    with pytest.raises(InputError, match="give 1 to 600 s"):
        StandOptions(duration_s=0.5)
    assert StandOptions().sim_params.servo is Servo.MOTOR and WalkOptions().sim_params.servo is Servo.IMPEDANCE


def test_a_subject_model_gives_the_body_and_is_recorded(tmp_path, capsys, no_figures):
    from synthetic_osim import total_mass_kg, write_osim
    model = write_osim(tmp_path / "subject.osim")
    out = tmp_path / "stand"
    assert main(["stand", "--duration", "1", "--subject", str(model), "--out", str(out)]) == 0
    config = json.loads((out / "config.json").read_text())
    assert config["body_source"]["kind"] == "subject" and config["body_source"]["source"] == str(model)
    assert config["options"]["subject_path"] == str(model)
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["model"]["source"] == "subject"
    # the subject's mass, not Wilson's
    assert abs(metrics["model"]["mass_kg"] - total_mass_kg()) < 1e-6 * total_mass_kg()
    assert main(["stand", "--subject", str(model), "--preset", "wilson-appendix"]) == 2
    assert "the body comes from one of them" in capsys.readouterr().err
