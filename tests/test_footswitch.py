"""Foot switches, basograph and the debounced four-state phase."""

from __future__ import annotations

import numpy as np
import pytest

from gaitlab.analysis import footswitch as fs
from gaitlab.analysis.gait import gait_events
from gaitlab.analysis.signals import PHASE_F, PHASE_H, PHASE_P, PHASE_S
from gaitlab.errors import InputError
from synthetic import scripted_gait_log, sphere_index, wilson_log


def _closed(log, threshold=10.0):
    return fs.switch_closed(log.sphere_normal_force_n, log.sphere_side, log.sphere_switch, threshold)


def test_switch_closes_strictly_above_threshold():
    log = wilson_log(3)
    heel = sphere_index(log, "r", "heel")
    log.sphere_normal_force_n[:, heel] = [9.9, 10.0, 10.1]
    closed = _closed(log)
    assert closed[:, 1, 0].tolist() == [False, False, True]
    assert not closed[:, 0].any() and not closed[:, 1, 1:].any()


def test_missing_switch_sphere_is_an_input_error():
    log = wilson_log(2)
    log.sphere_switch[log.sphere_switch == "met5"] = ""
    with pytest.raises(InputError, match="met5"):
        _closed(log)


def test_raw_phase_table():
    #                heel  met1   met5    expected
    table = [((0, 0, 0), PHASE_S), ((1, 0, 0), PHASE_H), ((1, 1, 0), PHASE_F), ((1, 0, 1), PHASE_F),
             ((1, 1, 1), PHASE_F), ((0, 1, 0), PHASE_P), ((0, 0, 1), PHASE_P), ((0, 1, 1), PHASE_P)]
    closed = np.array([[s, s] for s, _ in table], bool)
    phase = fs.raw_phase(closed)
    assert phase[:, 0].tolist() == [p for _, p in table] == phase[:, 1].tolist()


def test_debounce_takes_the_previous_state_for_short_blips():
    x = np.array([0] * 30 + [1] * 5 + [0] * 3 + [2] * 30 + [3] * 25 + [0] * 2)
    out = fs.debounce(x, 20)
    expected = np.array([0] * 38 + [2] * 30 + [3] * 27)
    np.testing.assert_array_equal(out, expected)
    np.testing.assert_array_equal(fs.debounce(np.array([1] * 4 + [2] * 30), 20), [2] * 34)  # leading blip
    np.testing.assert_array_equal(fs.debounce(x, 1), x)


def test_bouncing_heel_gives_one_heel_strike():
    """Heel chatter at contact (closed 3 ms / open 2 ms, three times) then a real H→F→P→S."""
    log = wilson_log(1000)
    heel, met1 = sphere_index(log, "l", "heel"), sphere_index(log, "l", "met1")
    f = log.sphere_normal_force_n
    start = 200
    for k in range(3):
        f[start + 5 * k:start + 5 * k + 3, heel] = 50.0
    f[start + 15:start + 400, heel] = 300.0
    f[start + 100:start + 500, met1] = 300.0
    closed = _closed(log)
    raw_strikes = gait_events(fs.raw_phase(closed)[:, 0])[0]
    assert len(raw_strikes) == 4  # without the debounce the chatter makes four "heel strikes"
    phase = fs.foot_phase(closed, log.dt_s, debounce_ms=20.0)
    hs, to, struck = gait_events(phase[:, 0])
    # the 2 ms gaps are bounce inside one contact: the heel strike is its first touch
    assert hs.tolist() == [start] and struck.tolist() == [PHASE_H]
    assert np.all(phase[start:start + 100, 0] == PHASE_H)
    assert to.tolist() == [start + 500]
    assert phase[start + 200, 0] == PHASE_F and phase[start + 450, 0] == PHASE_P


def test_basograph_reaches_the_number_of_closed_switches():
    log, phase = scripted_gait_log(duration_s=2.2)
    closed = _closed(log)
    baso = fs.basograph(closed, log.dt_s, cutoff_hz=20.0)
    counts = closed.sum(axis=2)
    # mid foot-flat (3 closed, 0.4 s long) and mid swing (0 closed): steady state within 1e-3
    left = 200 + 1000 + 300
    assert baso[left, 0] == pytest.approx(3.0, abs=1e-3) and counts[left, 0] == 3
    assert baso[left + 500, 0] == pytest.approx(0.0, abs=1e-3)
    assert baso.min() > -0.2 and baso.max() < 3.2  # small overshoot only (2nd order, zero phase)
    # it is a low-pass: the 1-sample H→F step is spread over ~10 ms
    k = 1200 + 100
    assert 0.5 < baso[k, 0] - 1.0 < 1.5


def test_basograph_short_log_and_bad_cutoff():
    closed = np.zeros((5, 2, 3), bool)
    closed[:, 0, :2] = True
    np.testing.assert_allclose(fs.basograph(closed, 1e-3), [[2.0, 0.0]] * 5, atol=1e-9)
    assert fs.basograph(closed[:1], 1e-3).shape == (1, 2)
    with pytest.raises(InputError, match="cutoff_hz"):
        fs.basograph(closed, 1e-3, cutoff_hz=600.0)


# ------------------------------------------------------------- phases from all of a foot's spheres
def _regions_loaded(log, threshold_n=10.0):
    regions = fs.sphere_regions(log.sphere_switch, log.toe_sphere_mask())
    return fs.region_loaded(log.sphere_normal_force_n, log.sphere_side, regions, threshold_n)


def _sphere(log, side, name):
    return log.sphere_names.index(f"{side}_sphere_{name}")


def test_regions_follow_the_sphere_layout():
    """Heel = the heel switch sphere, toe = the toe-link spheres, mid_met = the rest of the foot link."""
    log = wilson_log(2)
    regions = fs.sphere_regions(log.sphere_switch, log.toe_sphere_mask())
    names = {n.split("_sphere_")[1]: fs.REGIONS[r] for n, r in zip(log.sphere_names, regions) if n[0] == "r"}
    assert names == {"heel": "heel", "mid_medial": "mid_met", "mid_lateral": "mid_met", "met1": "mid_met",
                     "met5": "mid_met", "hallux": "toe", "toe_mid": "toe", "toe5": "toe"}
    # an explicit sphere_on_toe wins over the names; a name outside the default layout needs it
    log.sphere_on_toe = np.zeros(len(log.sphere_names), bool)
    assert not (fs.sphere_regions(log.sphere_switch, log.toe_sphere_mask()) == fs.REGION_TOE).any()
    log.sphere_on_toe = None
    log.sphere_names = ("l_sphere_claw",) + log.sphere_names[1:]
    with pytest.raises(InputError, match="sphere_on_toe"):
        log.toe_sphere_mask()


def test_push_off_on_the_toe_spheres_alone_is_stance():
    """H 100 ms, F 400 ms, P on met1 50 ms, then 100 ms loaded only on the toe spheres: that is still P."""
    log = wilson_log(1400)
    f = log.sphere_normal_force_n
    heel, met1 = sphere_index(log, "l", "heel"), sphere_index(log, "l", "met1")
    toes = [_sphere(log, "l", n) for n in ("hallux", "toe_mid")]
    f[200:700, heel] = 300.0
    f[300:750, met1] = 300.0
    f[750:850, toes] = 250.0  # heel and met spheres lifted by the heel rise; the toes carry the body
    phase = fs.foot_phase(_regions_loaded(log), log.dt_s)
    hs, to, struck = gait_events(phase[:, 0])
    assert hs.tolist() == [200] and struck.tolist() == [PHASE_H]
    assert to.tolist() == [850]  # toe off when the toes unload, not when the met heads do
    assert np.all(phase[700:850, 0] == PHASE_P) and phase[500, 0] == PHASE_F
    # the switch-only reading (heel, met1, met5) calls the loaded toe push-off swing
    switch_phase = fs.foot_phase(_closed(log), log.dt_s)
    assert gait_events(switch_phase[:, 0])[1].tolist() == [750]
    assert np.all(switch_phase[750:850, 0] == PHASE_S)


def test_heel_and_forefoot_chatter_stays_loaded_and_keeps_the_heel_strike():
    """Heel loaded from 200 ms; met1 closes and opens every 5 ms for 90 ms, then stays: H↔F chatter."""
    log = wilson_log(1200)
    f = log.sphere_normal_force_n
    heel, met1, met5 = (sphere_index(log, "l", w) for w in ("heel", "met1", "met5"))
    f[200:700, heel] = 300.0
    for k in range(9):
        f[200 + 10 * k + 5:200 + 10 * k + 10, met1] = 200.0  # 5 ms H, 5 ms F, ... until 290
    f[290:800, met1] = 200.0
    f[600:800, met5] = 100.0
    f[702:705, [met1, met5]] = 0.0  # a 3 ms drop of all load in push-off: no swing either
    phase = fs.foot_phase(_regions_loaded(log), log.dt_s, debounce_ms=20.0)
    hs, to, _ = gait_events(phase[:, 0])
    assert hs.tolist() == [200] and to.tolist() == [800]
    assert np.all(phase[200:800, 0] != PHASE_S)
    assert phase[250, 0] == PHASE_F  # the chatter reads as the first lasting sub-phase (F)
    assert np.all(phase[700:800, 0] == PHASE_P)
    # a one-stage debounce of the four-state code fills the chatter with S: the strike moves 85 ms late
    one_stage = fs.debounce(fs.raw_phase(_regions_loaded(log))[:, 0], 20)
    assert gait_events(one_stage)[0].tolist() == [285]  # where the last F blip joins the lasting F


def test_short_loaded_blips_in_swing_stay_swing():
    """A 5 ms toe scuff in mid swing is not a stance (the loaded-vs-swing debounce)."""
    log = wilson_log(1000)
    f = log.sphere_normal_force_n
    heel, met1 = sphere_index(log, "r", "heel"), sphere_index(log, "r", "met1")
    f[100:400, heel] = 300.0
    f[150:500, met1] = 300.0
    f[650:655, _sphere(log, "r", "hallux")] = 50.0
    f[800:1000, heel] = 300.0
    phase = fs.foot_phase(_regions_loaded(log), log.dt_s)
    assert np.all(phase[500:800, 1] == PHASE_S)
    assert gait_events(phase[:, 1])[0].tolist() == [100, 800]


def test_contact_debounce_closes_short_gaps_then_drops_short_contacts():
    #            swing  touch gap  stance  gap  stance  swing tap swing  stance
    runs = [(0, 50), (1, 16), (0, 11), (1, 300), (0, 17), (1, 200), (0, 300), (1, 5), (0, 300), (1, 30)]
    x = np.concatenate([np.full(n, bool(v)) for v, n in runs])
    out = fs.debounce_contact(x, 20)
    expected = np.concatenate([np.zeros(50, bool), np.ones(16 + 11 + 300 + 17 + 200, bool),
                               np.zeros(300 + 5 + 300, bool), np.ones(30, bool)])
    np.testing.assert_array_equal(out, expected)  # stance from the first touch; the tap is swing
    np.testing.assert_array_equal(fs.debounce_contact(x[:60], 20), np.zeros(60, bool))  # a lone 10 ms touch
    np.testing.assert_array_equal(fs.debounce_contact(x, 1), x)


def test_debounce_within_keeps_groups_apart():
    x = np.array([1] * 5 + [2] * 30 + [3] * 4 + [1] * 3 + [3] * 25)
    groups = np.array([0] * 39 + [1] * 28)
    out = fs.debounce_within(x, groups, 20)
    # group 0: the leading 1s take the first accepted (2), the trailing 3s the previous (2);
    # group 1: its leading 1s take its own first accepted state (3), not group 0's 2
    np.testing.assert_array_equal(out, [2] * 39 + [3] * 28)
    np.testing.assert_array_equal(fs.debounce_within(x, np.zeros_like(x), 1), x)
    np.testing.assert_array_equal(fs.debounce_within(np.array([1, 2, 1]), np.zeros(3), 20), [1, 2, 1])


def test_thresholds_are_validated():
    log = wilson_log(2)
    with pytest.raises(InputError, match="force_threshold_n"):
        fs.region_loaded(log.sphere_normal_force_n, log.sphere_side,
                         fs.sphere_regions(log.sphere_switch, log.toe_sphere_mask()), float("nan"))
