"""OpenSim .mot/.sto: round trip through the model's own joint definitions and signs."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from gaitlab.errors import InputError
from gaitlab.model import ACTUATED_JOINTS, joint_axis
from gaitlab.motion.opensim import load_opensim

RATE_HZ = 100.0
#: OpenSim's ground/pelvis/femur frames are y-up, x forward, z right; ours z-up, y left.
Y_UP_TO_Z_UP = Rotation.from_euler("x", 90, degrees=True)


def known_angles_rad(n: int = 120) -> np.ndarray:
    """(n, 12) smooth angles in our convention, all joints moving, within gait ranges."""
    t = np.arange(n) / RATE_HZ
    amplitude = np.radians([8, 6, 25, 30, 12, 6] * 2)
    offset = np.radians([2, 1, 10, 32, 0, 1] * 2)
    phase = np.linspace(0, 3, 12)
    return offset + amplitude * np.sin(2 * np.pi * 0.9 * t[:, None] + phase)


def opensim_hip_columns(side: str, yaw, roll, pitch) -> dict[str, np.ndarray]:
    """Our hip chain -> gait2392 hip coordinates (deg), from the model's joint definition:
    hip_flexion about z, hip_adduction about x (left: -x), hip_rotation about y (left: -y),
    applied in that order."""
    chain = (Rotation.from_rotvec(np.outer(yaw, joint_axis(side, "hip_yaw")))
             * Rotation.from_rotvec(np.outer(roll, joint_axis(side, "hip_roll")))
             * Rotation.from_rotvec(np.outer(pitch, joint_axis(side, "hip_pitch"))))
    in_opensim = Y_UP_TO_Z_UP.inv() * chain * Y_UP_TO_Z_UP
    flexion, adduction, rotation = np.degrees(in_opensim.as_euler("ZXY")).T
    mirror = -1.0 if side == "l" else 1.0
    return {f"hip_flexion_{side}": flexion, f"hip_adduction_{side}": mirror * adduction,
            f"hip_rotation_{side}": mirror * rotation}


def write_mot(path, columns: dict[str, np.ndarray], in_degrees: str = "yes", header_extra: str = "") -> None:
    n = len(next(iter(columns.values())))
    names = ["time", *columns]
    lines = ["ik_output", "version=1", f"nRows={n}", f"nColumns={len(names)}", f"inDegrees={in_degrees}"]
    if header_extra:
        lines.append(header_extra)
    lines += ["endheader", "\t".join(names)]
    for i in range(n):
        lines.append("\t".join(repr(float(v)) for v in [i / RATE_HZ, *(columns[c][i] for c in columns)]))
    path.write_text("\n".join(lines) + "\n")


def gait2392_columns(angles_rad: np.ndarray, knee_sign: float = -1.0) -> dict[str, np.ndarray]:
    q = {name: angles_rad[:, i] for i, name in enumerate(ACTUATED_JOINTS)}
    columns = {"pelvis_tx": np.linspace(0, 1, len(angles_rad)), "lumbar_extension": np.zeros(len(angles_rad))}
    for s in "rl":
        columns.update(opensim_hip_columns(s, q[f"{s}_hip_yaw"], q[f"{s}_hip_roll"], q[f"{s}_hip_pitch"]))
        columns[f"knee_angle_{s}"] = knee_sign * np.degrees(q[f"{s}_knee"])
        columns[f"ankle_angle_{s}"] = np.degrees(q[f"{s}_ankle_pitch"])
        columns[f"subtalar_angle_{s}"] = np.degrees(q[f"{s}_ankle_roll"])
    return columns


def test_round_trip_gait2392_negative_knee(tmp_path):
    angles = known_angles_rad()
    path = tmp_path / "ik.mot"
    write_mot(path, gait2392_columns(angles, knee_sign=-1.0))
    trial = load_opensim(path)
    assert np.abs(trial.angles_rad - angles).max() < 1e-9
    assert trial.meta["knee_angle_sign"] == -1
    assert trial.column("l_knee").min() > 0  # knee flexion + in our convention
    assert trial.time_s[0] == 0.0 and trial.meta["pelvis_compensation"] is False


def test_round_trip_rajagopal_positive_knee_in_radians(tmp_path):
    angles = known_angles_rad()
    columns = {c: np.radians(v) for c, v in gait2392_columns(angles, knee_sign=1.0).items() if c != "pelvis_tx"}
    path = tmp_path / "addbio.sto"
    write_mot(path, columns, in_degrees="no")
    trial = load_opensim(path)
    assert trial.meta["knee_angle_sign"] == 1
    assert np.abs(trial.angles_rad - angles).max() < 1e-9


@pytest.mark.parametrize("pelvis, expected", [
    # tilt about +z (right) swings a thigh fixed in the pelvis forward: world flexion + tilt
    ({"pelvis_tilt": 7.0}, {"l_hip_pitch": 7.0, "r_hip_pitch": 7.0}),
    # list about +x (forward) lowers the right hip: right thigh toward the midline, left away
    ({"pelvis_list": 4.0}, {"l_hip_roll": -4.0, "r_hip_roll": 4.0}),
    # rotation about +y (up) alone is the heading, which is removed
    ({"pelvis_rotation": 35.0}, {}),
])
def test_pelvis_compensation_references_hips_to_the_upright_frame(tmp_path, pelvis, expected):
    n = 100
    angles = np.zeros((n, 12))
    angles[:, [3, 9]] = np.radians(20.0)  # knees flexed so the knee sign reads gait2392
    columns = gait2392_columns(angles)
    columns.update({name: np.full(n, pelvis.get(name, 0.0)) for name in ("pelvis_tilt", "pelvis_list", "pelvis_rotation")})
    path = tmp_path / "pelvis.mot"
    write_mot(path, columns)
    # a static pose: every column is constant, kept as given (keep_constant) to test the geometry
    raw = load_opensim(path, pelvis_compensation=False, keep_constant=True)
    compensated = load_opensim(path, pelvis_compensation=True, keep_constant=True)
    auto = load_opensim(path, keep_constant=True)  # the file has the three pelvis columns: on
    assert raw.meta["pelvis_compensation"] is False and compensated.meta["pelvis_compensation"] is True
    assert auto.meta["pelvis_compensation"] is True and auto.meta["pelvis_compensation_source"] == "auto"
    assert np.array_equal(auto.angles_rad, compensated.angles_rad)
    assert np.abs(raw.angles_rad - angles).max() < 1e-12
    for i, joint in enumerate(ACTUATED_JOINTS):
        want = np.radians(expected.get(joint, 0.0)) + angles[0, i]
        assert np.abs(compensated.column(joint) - want).max() < 1e-9, joint


def test_missing_header_unit_and_columns_are_refused(tmp_path):
    angles = known_angles_rad()
    columns = gait2392_columns(angles)
    path = tmp_path / "nounit.mot"
    write_mot(path, columns, in_degrees="maybe")
    with pytest.raises(InputError, match=r"nounit\.mot.*inDegrees"):
        load_opensim(path)
    del columns["subtalar_angle_l"]
    path = tmp_path / "partial.mot"
    write_mot(path, columns)
    with pytest.raises(InputError, match=r"partial\.mot.*subtalar_angle_l"):
        load_opensim(path)
    trial = load_opensim(path, allow_missing=True)
    assert trial.meta["filled_with_zeros"] == ["subtalar_angle_l"]
    assert np.abs(trial.column("l_ankle_roll")).max() == 0.0
    with pytest.raises(InputError, match="pelvis_tilt"):
        load_opensim(path, pelvis_compensation=True)
