"""Gait events, strides and spatiotemporal parameters on a scripted H→F→P→S walk."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.analysis import gait
from gaitlab.analysis.signals import PHASE_F, PHASE_H, PHASE_S
from gaitlab.analysis.zmp import center_of_pressure
from synthetic import SWITCH_FORCES_N, foot_sphere_xy, scripted_gait_log


@pytest.fixture(scope="module")
def walk():
    log, phase = scripted_gait_log()  # 5.2 s; left strikes at 0.2 s + k, right at 0.7 s + k
    events = [gait.gait_events(phase[:, i]) for i in range(2)]
    return log, phase, events


def test_events_are_exact(walk):
    _, _, events = walk
    (hs_l, to_l, struck_l), (hs_r, to_r, struck_r) = events
    assert hs_l.tolist() == [200, 1200, 2200, 3200, 4200]
    assert to_l.tolist() == [800, 1800, 2800, 3800, 4800]
    assert hs_r.tolist() == [700, 1700, 2700, 3700, 4700]
    assert to_r.tolist() == [300, 1300, 2300, 3300, 4300]  # the log starts mid-stance on the right
    assert set(struck_l) == set(struck_r) == {PHASE_H}


def test_side_parameters(walk):
    log, phase, events = walk
    for i in range(2):
        p = gait.side_parameters(phase[:, i], events[i][0], log.dt_s)
        assert p["strides"] == 4
        assert p["stance_pct"] == pytest.approx(60.0, abs=1e-9)
        assert p["swing_pct"] == pytest.approx(40.0, abs=1e-9)
        assert p["stride_time_s"] == pytest.approx(1.0, abs=1e-12)
        assert p["phases_seen"] == ["HFPS"] * 4 and p["hfps_fraction"] == 1.0
    assert gait.double_support_pct(phase != PHASE_S, [e[0] for e in events]) == pytest.approx(20.0, abs=1e-9)
    assert gait.stance_pct(phase[:, 0] != PHASE_S, events[0][0]) == pytest.approx(60.0, abs=1e-9)
    assert gait.cadence_steps_per_min([1.0, 1.0]) == pytest.approx(120.0)


def test_flat_foot_gait_strikes_into_foot_flat():
    log, phase = scripted_gait_log(duration_s=3.2, durations_s={"H": 0.0, "F": 0.5, "P": 0.1, "S": 0.4})
    hs, _, struck = gait.gait_events(phase[:, 0])
    assert set(struck) == {PHASE_F}
    p = gait.side_parameters(phase[:, 0], hs, log.dt_s)
    assert p["phases_seen"] == ["FPS"] * p["strides"] and p["hfps_fraction"] == 0.0


def test_stride_index_and_cycle_percentage(walk):
    log, _, events = walk
    idx, pct = gait.stride_arrays([e[0] for e in events], len(log.time_s))
    assert idx[199, 0] == -1 and np.isnan(pct[199, 0])
    assert idx[200, 0] == 0 and pct[200, 0] == 0.0
    assert idx[700, 0] == 0 and pct[700, 0] == pytest.approx(50.0)
    assert idx[1200, 0] == 1 and pct[1200, 0] == 0.0
    assert idx[4500, 0] == 4 and np.isnan(pct[4500, 0])  # the incomplete last stride
    assert np.nanmax(pct) < 100.0


def _foot_flat_cop_offset(side):
    forces = np.zeros(8)
    forces[[0, 3, 4]] = SWITCH_FORCES_N[PHASE_F]  # heel, met1, met5 are spheres 0, 3, 4
    return forces @ foot_sphere_xy(side) / forces.sum()


def test_step_length_and_width_from_mid_stance_cop():
    log, phase = scripted_gait_log(step_length_m=0.3, step_width_m=0.2)
    cop = np.stack([center_of_pressure(log.sphere_normal_force_n, log.sphere_contact_position_in_world_m,
                                       log.sphere_mask(s)) for s in "lr"], axis=1)
    events = [gait.gait_events(phase[:, i]) for i in range(2)]
    length, width = gait.step_length_width(cop, [e[0] for e in events], [e[1] for e in events])
    # the mid-stance CoP sits at the same x in both feet; its y offset is mirrored (met1/met5 asymmetry)
    expected_width = 0.2 + _foot_flat_cop_offset("l")[1] - _foot_flat_cop_offset("r")[1]
    assert length == pytest.approx(0.3, abs=1e-9)
    assert width == pytest.approx(expected_width, abs=1e-9)
    assert abs(expected_width - 0.2) > 1e-3  # the offset is real, so the test checks the reference point


@pytest.mark.parametrize("slip_m", [0.0, 0.005])
def test_slip_per_stance(slip_m):
    log, phase = scripted_gait_log(slip_m_per_stance=slip_m)
    for i, side in enumerate("lr"):
        hs, to, _ = gait.gait_events(phase[:, i])
        mask = log.sphere_mask(side)
        disp = gait.contact_displacement(log.sphere_normal_force_n[:, mask],
                                         log.sphere_contact_position_in_world_m[:, mask])
        slip = gait.slip_per_stance_mm(disp, gait.stances(hs, to))
        assert len(slip) == (5 if side == "l" else 4)  # the last right stance runs past the end
        # the points slide slip_m over the 600-sample stance; the last sample's move is after toe off
        np.testing.assert_allclose(slip, 1000 * slip_m * 599 / 600, atol=1e-9)


@pytest.mark.parametrize("n_stances", [4, 5])
def test_step_length_and_width_with_an_odd_number_of_steps(n_stances):
    """Four stances make three steps (two to the left, one to the right): their mean vector
    points 1/3 of a width sideways, the strides' mean does not: length and width stay exact."""
    log, phase = scripted_gait_log(step_length_m=0.3, step_width_m=0.2)
    cop = np.stack([center_of_pressure(log.sphere_normal_force_n, log.sphere_contact_position_in_world_m,
                                       log.sphere_mask(s)) for s in "lr"], axis=1)
    events = [gait.gait_events(phase[:, i]) for i in range(2)]
    hs = sorted((h, i) for i in range(2) for h in events[i][0])[:n_stances]
    kept = [np.array([h for h, i in hs if i == side]) for side in range(2)]
    length, width = gait.step_length_width(cop, kept, [e[1] for e in events])
    expected_width = 0.2 + _foot_flat_cop_offset("l")[1] - _foot_flat_cop_offset("r")[1]
    assert length == pytest.approx(0.3, abs=1e-9)
    assert width == pytest.approx(expected_width, abs=1e-9)
