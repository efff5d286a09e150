"""Foot switches (basography), loaded foot regions and the debounced foot phase.

Two readings of the same contact spheres (``SimLog.sphere_normal_force_n``):

* the thesis's **foot switches**: the heel, 1st and 5th metatarsal-head spheres of each
  foot (``SimLog.sphere_switch``), summed and low-passed into the basograph;
* the **foot phase** from *all* of a foot's spheres, grouped into three regions from the
  sphere layout: ``heel`` (the heel switch spheres), ``mid_met`` (the other spheres of the
  foot link: mid-foot and metatarsal heads) and ``toe`` (the spheres on the toe link,
  ``ContactSphere.on_toe``). The foot is loaded while any of its spheres carries more than
  the threshold; heel only = H, heel with mid_met or toe = F, mid_met or toe without the
  heel = P (push-off on the met heads or on the toes alone), nothing = S.

Thresholds are given to these array functions in N; :func:`gaitlab.analysis.compute_signals`
derives them from fractions of body weight (``*_BW`` defaults below).

Side index 0 = left, 1 = right; switch index in :data:`gaitlab.model.SWITCHES` order
("heel", "met1", "met5"); region index in :data:`REGIONS` order.
"""

from __future__ import annotations

import numpy as np

from gaitlab.analysis.params import (  # noqa: F401 (FORCE_THRESHOLD_BW: re-exported)
    BASOGRAPH_ORDER, CONTACT_DEBOUNCE_MS, CUTOFF_HZ, DEBOUNCE_MS, FORCE_THRESHOLD_BW,
)
from gaitlab.analysis.signals import PHASE_F, PHASE_H, PHASE_P, PHASE_S
from gaitlab.errors import InputError
from gaitlab.model.body import SIDES, SWITCHES
from gaitlab.runlength import run_ids, run_lengths

#: Foot regions of :func:`sphere_regions`, in index order.
REGIONS = ("heel", "mid_met", "toe")
REGION_HEEL, REGION_MID_MET, REGION_TOE = 0, 1, 2


def _check_threshold(force_threshold_n: float) -> None:
    if not (np.isfinite(force_threshold_n) and force_threshold_n >= 0):
        raise InputError(f"force_threshold_n={force_threshold_n}: must be a finite force >= 0 N")


def switch_closed(sphere_normal_force_n: np.ndarray, sphere_side: np.ndarray, sphere_switch: np.ndarray,
                  force_threshold_n: float) -> np.ndarray:
    """Switch states: closed where the switch sphere's normal force exceeds the threshold.

    Parameters
    ----------
    sphere_normal_force_n : (N, S) normal forces in N.
    sphere_side : (S,) "l" or "r".
    sphere_switch : (S,) "heel", "met1", "met5" or "".
    force_threshold_n : threshold in N.

    Returns
    -------
    (N, 2, 3) bool [step, side, switch].
    """
    _check_threshold(force_threshold_n)
    force = np.asarray(sphere_normal_force_n, float)
    side, switch = np.asarray(sphere_side), np.asarray(sphere_switch)
    closed = np.zeros((len(force), len(SIDES), len(SWITCHES)), bool)
    for i, s in enumerate(SIDES):
        for j, w in enumerate(SWITCHES):
            mask = (side == s) & (switch == w)
            if not mask.any():
                raise InputError(f"SimLog.sphere_switch: no {w!r} switch sphere on side {s!r}; "
                                 f"mark one sphere per switch and side")
            closed[:, i, j] = (force[:, mask] > force_threshold_n).any(axis=1)
    return closed


def sphere_regions(sphere_switch: np.ndarray, sphere_on_toe: np.ndarray) -> np.ndarray:
    """Region of each sphere from the layout: heel switch spheres, other foot-link spheres, toe link.

    Parameters
    ----------
    sphere_switch : (S,) "heel", "met1", "met5" or "".
    sphere_on_toe : (S,) bool, True for the spheres on the toe link.

    Returns
    -------
    (S,) int region codes: REGION_HEEL, REGION_MID_MET or REGION_TOE.
    """
    switch, on_toe = np.asarray(sphere_switch), np.asarray(sphere_on_toe, bool)
    if switch.shape != on_toe.shape:
        raise InputError(f"sphere_on_toe has shape {on_toe.shape}, sphere_switch {switch.shape}: one per sphere")
    heel = switch == "heel"
    if np.any(heel & on_toe):
        raise InputError("SimLog: a 'heel' switch sphere is marked on the toe link; check sphere_on_toe")
    return np.where(on_toe, REGION_TOE, np.where(heel, REGION_HEEL, REGION_MID_MET))


def region_loaded(sphere_normal_force_n: np.ndarray, sphere_side: np.ndarray, sphere_region: np.ndarray,
                  force_threshold_n: float) -> np.ndarray:
    """Which regions of each foot carry load: any of the region's spheres above the threshold.

    Parameters
    ----------
    sphere_normal_force_n : (N, S) normal forces in N.
    sphere_side : (S,) "l" or "r".
    sphere_region : (S,) region codes from :func:`sphere_regions`.
    force_threshold_n : per-sphere threshold in N (strictly above = loaded).

    Returns
    -------
    (N, 2, 3) bool [step, side, region]; ``.any(axis=2)`` is the foot's loaded mask. A foot
    without toe spheres has its toe column all False; a foot without heel or mid_met
    spheres is an InputError (its phases would be undefined).
    """
    _check_threshold(force_threshold_n)
    force = np.asarray(sphere_normal_force_n, float)
    side, region = np.asarray(sphere_side), np.asarray(sphere_region)
    loaded = np.zeros((len(force), len(SIDES), len(REGIONS)), bool)
    for i, s in enumerate(SIDES):
        for j, name in enumerate(REGIONS):
            mask = (side == s) & (region == j)
            if not mask.any():
                if j == REGION_TOE:
                    continue
                raise InputError(f"contact spheres: no {name!r} sphere on side {s!r}; each foot needs a heel "
                                 f"switch sphere and at least one other foot-link sphere")
            loaded[:, i, j] = (force[:, mask] > force_threshold_n).any(axis=1)
    return loaded


def basograph(closed: np.ndarray, dt_s: float, cutoff_hz: float = CUTOFF_HZ,
              order: int = BASOGRAPH_ORDER) -> np.ndarray:
    """The thesis's basograph: closed switches of each foot summed (0–3), low-passed.

    Zero-phase Butterworth (``scipy.signal.sosfiltfilt``, offline); logs shorter than the
    filter's default padding are padded with what they have.

    Parameters
    ----------
    closed : (N, 2, 3) bool switch states.
    dt_s : sampling step in s.
    cutoff_hz : low-pass cutoff in Hz (below the Nyquist frequency 1/(2 dt)).
    order : Butterworth order (doubled by the forward-backward pass).

    Returns
    -------
    (N, 2) basograph per foot (number of closed switches).
    """
    from scipy.signal import butter, sosfiltfilt
    total = np.asarray(closed, float).sum(axis=2)
    nyquist_hz = 0.5 / dt_s
    if not 0.0 < cutoff_hz < nyquist_hz:
        raise InputError(f"cutoff_hz={cutoff_hz}: the basograph cutoff must lie in (0, {nyquist_hz:g}) Hz")
    if len(total) < 2:
        return total
    sos = butter(order, cutoff_hz, fs=1.0 / dt_s, output="sos")
    padlen = 3 * (2 * len(sos) + 1 - min((sos[:, 2] == 0).sum(), (sos[:, 5] == 0).sum()))
    return sosfiltfilt(sos, total, axis=0, padlen=min(padlen, len(total) - 1))


def raw_phase(closed: np.ndarray) -> np.ndarray:
    """Phase per foot, no debounce: (N, 2) int codes.

    Parameters
    ----------
    closed : (N, 2, 3) bool, the heel column first, then two forefoot columns: the loaded
        regions (heel, mid_met, toe) of :func:`region_loaded` (the phase of the lab), or the
        switches (heel, met1, met5) of :func:`switch_closed` (the thesis's switch-only phase).

    Returns
    -------
    (N, 2) int: heel only = H, heel and forefoot = F, forefoot only = P, none = S.
    """
    closed = np.asarray(closed, bool)
    heel = closed[..., 0]
    fore = closed[..., 1] | closed[..., 2]
    phase = np.full(heel.shape, PHASE_S, int)
    phase[heel & ~fore] = PHASE_H
    phase[heel & fore] = PHASE_F
    phase[~heel & fore] = PHASE_P
    return phase


def debounce(states: np.ndarray, min_steps: int) -> np.ndarray:
    """Accept a state only if it persists ``min_steps`` samples; shorter runs take the
    previous accepted state (leading short runs take the first accepted one).

    Parameters
    ----------
    states : (N,) int codes.
    min_steps : minimum run length in samples.

    Returns
    -------
    (N,) debounced codes.
    """
    starts, lengths, values = run_lengths(states)
    accepted = lengths >= min_steps
    if min_steps <= 1 or not accepted.any() or accepted.all():
        return np.asarray(states).copy()
    source = np.where(accepted, np.arange(len(values)), -1)
    source = np.maximum.accumulate(source)
    source[source < 0] = np.flatnonzero(accepted)[0]
    return np.repeat(values[source], lengths)


def debounce_contact(loaded: np.ndarray, min_steps: int) -> np.ndarray:
    """Debounced loaded-vs-swing mask of one foot: short gaps closed, then short contacts opened.

    1. a gap (unloaded run between two loaded samples) shorter than ``min_steps`` is
       contact bounce or chatter: it becomes loaded;
    2. then a loaded run shorter than ``min_steps`` (a scuff or a tap in swing) becomes swing.

    So a contact begins at its first touch when it lasts, and short bounces neither split a
    stance nor delay its heel strike. Unloaded runs at the log's ends are not gaps.

    Parameters
    ----------
    loaded : (N,) bool, the raw loaded mask.
    min_steps : minimum duration in samples of a gap and of a contact.

    Returns
    -------
    (N,) bool.
    """
    loaded = np.asarray(loaded, bool)
    if min_steps <= 1 or len(loaded) == 0:
        return loaded.copy()
    _, lengths, values = run_lengths(loaded)
    inner = np.zeros(len(values), bool)
    inner[1:-1] = True
    closed = np.repeat(values | (inner & (lengths < min_steps)), lengths)
    _, lengths, values = run_lengths(closed)
    return np.repeat(values & (lengths >= min_steps), lengths)


def debounce_within(states: np.ndarray, groups: np.ndarray, min_steps: int) -> np.ndarray:
    """:func:`debounce` applied separately inside each group of consecutive samples.

    A run shorter than ``min_steps`` takes the previous accepted state of its own group (the
    group's first accepted one for leading short runs); a group without any accepted run
    keeps its states. No state crosses a group boundary.

    Parameters
    ----------
    states : (N,) int codes.
    groups : (N,) group labels, constant over each group (e.g. a run number).
    min_steps : minimum run length in samples.
    """
    import pandas as pd
    states, groups = np.asarray(states), np.asarray(groups)
    if min_steps <= 1 or len(states) == 0:
        return states.copy()
    starts, lengths, _ = run_lengths(np.column_stack([states, groups]))
    values = states[starts]
    accepted = pd.Series(np.where(lengths >= min_steps, values, np.nan))
    by_group = accepted.groupby(groups[starts])
    source = by_group.ffill().fillna(by_group.bfill())
    out = np.where(source.isna(), values, source.to_numpy())
    return np.repeat(out.astype(states.dtype), lengths)


def foot_phase(region_loaded: np.ndarray, dt_s: float, debounce_ms: float = DEBOUNCE_MS,
               contact_debounce_ms: float = CONTACT_DEBOUNCE_MS) -> np.ndarray:
    """Debounced four-state phase per foot, (N, 2) int (PHASE_S/H/F/P).

    Two stages, so that contact chatter never turns a loaded foot into swing:

    1. loaded vs swing: the foot's loaded mask (any region loaded) is debounced
       (:func:`debounce_contact`: gaps shorter than ``contact_debounce_ms`` inside a contact
       are loaded, then contacts shorter than it are swing); its edges are the heel strikes
       (the first touch of a lasting contact) and toe offs.
    2. inside each debounced loaded run only, the sub-phase H/F/P of :func:`raw_phase`:
       samples of the run with nothing loaded (a gap shorter than the debounce) take the
       sub-phase of the loaded sample before them (after them at the run's start), then the
       sub-phases are debounced within the run (:func:`debounce_within`, ``debounce_ms``).
       S never appears inside a loaded run and no loaded sample outside the stance runs is kept.

    Parameters
    ----------
    region_loaded : (N, 2, 3) bool from :func:`region_loaded` (or switch states, same layout).
    dt_s : sampling step in s.
    debounce_ms : minimum duration of a sub-phase H/F/P in ms (0 or one step: no debounce).
    contact_debounce_ms : minimum duration of a contact and of a gap in it, ms.
    """
    import pandas as pd
    for name, value in (("debounce_ms", debounce_ms), ("contact_debounce_ms", contact_debounce_ms)):
        if not value >= 0:
            raise InputError(f"{name}={value}: must be >= 0 ms")
    min_steps = max(1, int(round(debounce_ms * 1e-3 / dt_s)))
    contact_steps = max(1, int(round(contact_debounce_ms * 1e-3 / dt_s)))
    region_loaded = np.asarray(region_loaded, bool)
    raw = raw_phase(region_loaded)
    loaded = region_loaded.any(axis=2)
    phase = np.full(raw.shape, PHASE_S, int)
    for i in range(raw.shape[1]):
        stance = debounce_contact(loaded[:, i], contact_steps)
        run = run_ids(stance)
        sub = pd.Series(np.where(raw[:, i] == PHASE_S, np.nan, raw[:, i])).groupby(run)
        filled = sub.ffill().fillna(sub.bfill())  # every stance run holds loaded samples
        filled = filled.fillna(PHASE_S).to_numpy().astype(int)  # the swing runs (not used)
        phase[stance, i] = debounce_within(filled[stance], run[stance], min_steps)
    return phase
