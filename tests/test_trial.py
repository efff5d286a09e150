"""The one shared validation of loaded tables (columns.validated_columns): constant columns,
--allow-missing limits, the declared-unit sanity rules."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from gaitlab.errors import InputError
from gaitlab.motion.trials.columns import CONSTANT_PTP, RADIANS_PEAK_MAX, RADIANS_RANGE_MIN, validated_columns

RATE_HZ = 100.0
N = 120
COLUMNS = [f"j{i}" for i in range(12)]


def frame(values: dict[str, np.ndarray] | None = None, base_deg: float = 20.0, amplitude_deg: float = 15.0):
    """time + 12 joint columns swinging ``base ± amplitude`` (file unit), phase-shifted; ``values`` override."""
    t = np.arange(N) / RATE_HZ
    cols = {"time": t}
    for i, c in enumerate(COLUMNS):
        cols[c] = base_deg + amplitude_deg * np.sin(2 * np.pi * t / 1.2 + 0.5 * i)
    cols.update(values or {})
    return pd.DataFrame(cols)


def validate(table, unit="deg", **kwargs):
    return validated_columns("t.csv", table, time_column="time", columns=COLUMNS, unit=unit, **kwargs)


def test_constant_column_is_zeroed_with_a_warning_naming_it_and_its_value():
    table = frame({"j5": np.full(N, 15.0)})
    with pytest.warns(UserWarning, match=r"t\.csv: column 'j5' is constant at 15 deg.*taken as 0.*--keep-constant"):
        _, values, meta = validate(table)
    assert np.all(values["j5"] == 0.0)
    assert meta.constant_columns_zeroed == {"j5": 15.0} and meta.constant_columns_kept == {}
    assert len(meta.warnings) == 1 and "'j5'" in meta.warnings[0]
    assert np.array_equal(values["j4"], table["j4"].to_numpy())  # moving columns untouched


def test_keep_constant_keeps_the_value_and_records_it():
    _, values, meta = validate(frame({"j5": np.full(N, 15.0)}), keep_constant=True)
    assert np.all(values["j5"] == 15.0)
    assert meta.constant_columns_kept == {"j5": 15.0} and meta.constant_columns_zeroed == {}
    assert meta.warnings == ()


def test_constant_tolerance_is_a_millionth_of_the_unit():
    ripple = np.sin(np.arange(N))  # peak-to-peak ~2
    below = 15.0 + 0.4 * CONSTANT_PTP * ripple   # ptp 0.8e-6 deg: still a locked coordinate
    above = 15.0 + 5.0 * CONSTANT_PTP * ripple   # ptp 1e-5 deg: a (tiny) measured motion
    _, values, meta = validate(frame({"j1": below, "j2": above}))
    assert list(meta.constant_columns_zeroed) == ["j1"]
    assert meta.constant_columns_zeroed["j1"] == pytest.approx(15.0, abs=1e-6)
    assert np.all(values["j1"] == 0.0) and np.array_equal(values["j2"], above)


def test_optional_and_filled_columns_are_not_zeroed():
    table = frame({"pelvis_tilt": np.full(N, 7.0)}).drop(columns=["j11"])
    _, values, meta = validated_columns("t.csv", table, time_column="time", columns=COLUMNS, unit="deg",
                                        optional=["pelvis_tilt"], allow_missing=True)
    assert np.all(values["pelvis_tilt"] == 7.0)
    assert meta.filled_with_zeros == ("j11",) and meta.constant_columns_zeroed == {}


def test_allow_missing_fills_at_most_half_of_the_joints():
    six_missing = frame().drop(columns=COLUMNS[:6])
    _, values, meta = validate(six_missing, allow_missing=True)
    assert list(meta.filled_with_zeros) == COLUMNS[:6] and np.all(values["j0"] == 0.0)
    seven_missing = frame().drop(columns=COLUMNS[:7])
    with pytest.raises(InputError, match=r"t\.csv: 7 of 12 joint columns are missing \(j0, j1, j2, j3, \.\.\.\)"
                                         r".*at most half.*rename"):
        validate(seven_missing, allow_missing=True)


@pytest.mark.parametrize("base, amplitude", [
    (2.0, 1.0),     # a nearly static trial: 1..3 deg, every angle under 3.2 deg
    (0.0, 0.2),     # quiet standing around the zero pose: +-0.2 deg
    (1.5, 1.2),     # 0.3..2.7 deg
])
def test_small_angle_degrees_file_is_accepted(base, amplitude):
    table = frame(base_deg=base, amplitude_deg=amplitude)
    assert table[COLUMNS].abs().to_numpy().max() < 3.2
    _, values, meta = validate(table)
    assert np.array_equal(values["j3"], table["j3"].to_numpy()) and meta.warnings == ()


def test_radians_walking_data_labelled_degrees_is_refused():
    walk_rad = frame(base_deg=np.radians(30.0), amplitude_deg=np.radians(28.0))  # 0.03..1.0 rad
    with pytest.raises(InputError, match=r"t\.csv: angles declared in degrees.*look like radians; declare rad"):
        validate(walk_rad)
    # the same numbers declared as radians load
    _, values, _ = validate(walk_rad, unit="rad")
    assert np.array_equal(values["j0"], walk_rad["j0"].to_numpy())


def test_radians_rule_thresholds():
    """Refused only when every |value| <= pi/2 AND some column moves >= 0.5 (the file's unit)."""
    moving = RADIANS_RANGE_MIN / 2 + 0.01  # amplitude: range just above the threshold
    with pytest.raises(InputError, match="look like radians"):
        validate(frame(base_deg=0.5, amplitude_deg=moving))
    # the same motion with one joint held past pi/2: not walking radians
    held = frame(base_deg=0.5, amplitude_deg=moving, values={"j7": np.linspace(RADIANS_PEAK_MAX + 0.05, 1.7, N)})
    validate(held)
    # nothing moves 0.5: not a walk in radians either
    validate(frame(base_deg=0.5, amplitude_deg=RADIANS_RANGE_MIN / 2 - 0.01))


def test_degrees_labelled_radians_is_refused():
    with pytest.raises(InputError, match=r"column 'j\d+'.*declared in radians.*2\*pi.*declare deg"):
        validate(frame(), unit="rad")


# ----------------------------------------------------------------------------------------------
# TrialMeta: typed fields, and the same config.json keys and values as the string-keyed dict had
# ----------------------------------------------------------------------------------------------

#: The keys config.json's ``trial.meta`` held before TrialMeta, per loader (besides the four of the checks).
CHECK_KEYS = {"filled_with_zeros", "warnings", "constant_columns_zeroed", "constant_columns_kept"}
CONFIG_KEYS = {
    "opensim": {"format", "angle_units_in_file", "header", "source_columns", "pelvis_compensation",
                "pelvis_compensation_source", "pelvis_compensation_note", "knee_angle_sign", "knee_angle_sign_source",
                "knee_angle_sign_note", "time_offset_s"},
    "csv": {"format", "angle_units_in_file", "comments", "pelvis_compensation", "pelvis_compensation_source",
            "pelvis_compensation_note", "knee_angle_sign", "knee_angle_sign_source", "knee_angle_sign_note",
            "time_offset_s"},
    "deepmimic": {"format", "clip", "loop", "source_frames", "frame_interval_s", "pelvis_compensation",
                  "pelvis_compensation_source", "pelvis_compensation_note", "knee_angle_sign",
                  "knee_angle_sign_source", "knee_angle_sign_note", "time_offset_s", "angle_units_in_file",
                  "root_position_in_world_m", "root_advance_m", "forward_speed_m_s", "pelvis_tilt_range_deg",
                  "pelvis_roll_range_deg", "pelvis_heading_range_deg", "ankle_residual_yaw_deg"},
}


def _loaded_trials(tmp_path):
    from gaitlab.motion.trials.csvtrial import write_csv
    from gaitlab.motion.trials.loaders import default_trial, load_trial
    from test_opensim import gait2392_columns, known_angles_rad, write_mot
    write_mot(tmp_path / "ik.mot", gait2392_columns(known_angles_rad()))
    clip = default_trial()
    write_csv(clip, tmp_path / "clip.csv")
    return {"opensim": load_trial(tmp_path / "ik.mot"), "csv": load_trial(tmp_path / "clip.csv"), "deepmimic": clip}


def test_trial_meta_writes_the_config_keys_it_always_wrote_and_round_trips(tmp_path):
    from gaitlab.jsonable import to_jsonable
    from gaitlab.motion.trials.resample import repeat, resample
    from gaitlab.motion.trials.trial import TrialMeta
    trials = _loaded_trials(tmp_path)
    for kind, trial in trials.items():
        as_json = to_jsonable(trial.meta.to_dict(), max_array_size=16)  # as replay writes config.json
        assert set(as_json) == CHECK_KEYS | CONFIG_KEYS[kind], kind
        assert as_json["pelvis_compensation"] is trial.meta.pelvis_compensation.applied
        assert as_json["knee_angle_sign_note"] == trial.meta.knee_angle_sign.note
        assert as_json["time_offset_s"] == trial.meta.time_offset_s
    clip = trials["deepmimic"]
    assert clip.meta.source_foot_height_m.shape == (len(clip.time_s), 2)  # long array: kept in the trial, not JSON
    replayed = resample(repeat(clip, 2), 0.01, lowpass_hz=6.0)
    for meta in [t.meta for t in trials.values()] + [replayed.meta]:
        again = TrialMeta.from_dict(meta.to_dict())
        assert to_jsonable(again.to_dict()) == to_jsonable(meta.to_dict())
        assert again.pelvis_compensation == meta.pelvis_compensation and again.resampled == meta.resampled
    assert replayed.meta.repeated_cycles == 2 and replayed.meta.resampled.dt_s == 0.01
    assert set(to_jsonable(replayed.meta.to_dict(), max_array_size=16)) == (
        CHECK_KEYS | CONFIG_KEYS["deepmimic"] | {"repeated_cycles", "resampled"})


def test_a_trial_made_in_memory_may_pass_a_plain_dict_and_extra_cannot_shadow_a_field():
    from gaitlab.motion.trials.trial import JointTrial, TrialMeta
    heights = np.zeros((5, 2))
    trial = JointTrial(np.arange(5) * 0.1, np.zeros((5, 12)), "walk:test",
                       meta={"step_length_m": 0.3, "source_foot_height_m": heights})
    assert isinstance(trial.meta, TrialMeta) and trial.meta.extra == {"step_length_m": 0.3}
    assert trial.meta.source_foot_height_m is not None and trial.meta.time_offset_s == 0.0
    assert trial.meta.pelvis_compensation is None and trial.meta.warnings == ()
    with pytest.raises(ValueError, match="extra may not hold typed fields: knee_angle_sign_note, warnings"):
        TrialMeta(extra={"warnings": [], "knee_angle_sign_note": "x"})


def test_a_mapping_of_float_arrays_is_checked_as_the_same_table():
    """A format whose channels are numbers already (DeepMimic's JSON) passes a mapping, no DataFrame: the same
    checks give the same values, NaN-gap interpolation, zeroed constants and refusals."""
    gap = frame()["j3"].to_numpy().copy()
    gap[40:42] = np.nan  # 20 ms: interpolated
    table = frame({"j3": gap, "j5": np.full(N, 15.0)})
    mapping = {name: table[name].to_numpy() for name in table.columns}
    with pytest.warns(UserWarning):
        time_df, values_df, meta_df = validate(table)
    with pytest.warns(UserWarning):
        time_map, values_map, meta_map = validate(mapping)
    assert np.array_equal(time_df, time_map) and meta_df == meta_map
    assert all(np.array_equal(values_df[c], values_map[c]) for c in COLUMNS)
    assert np.isfinite(values_map["j3"]).all() and np.all(values_map["j5"] == 0.0)
    mapping["j7"] = np.where(np.arange(N) == 9, np.inf, mapping["j7"])
    with pytest.raises(InputError, match=r"column 'j7' row 9: infinite value"):
        validate(mapping)
