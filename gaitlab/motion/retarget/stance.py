"""Stance timing of a source trial from its kinematics alone, and the load share between the feet.

A joint-angle trial carries no ground: only where each foot is relative to the trunk. A
foot on the ground moves BACKWARD relative to the trunk at about the walking speed, a
swinging foot moves forward; so :func:`stance_timing` calls a foot in stance while its heel
or its toe tip (sole points from the forward kinematics with the trunk upright at the
origin) moves backward faster than a fraction of the walking speed, the horizontal
velocities low-passed at ``lowpass_hz`` (zero phase). It needs no ground height, so it does
not depend on how Wilson's segments differ from the subject's (the "lower foot is in
stance" rule does, badly: on a real walk it gave 7 % double support where the plates say 27 %).

The walking speed is local: the median backward speed of those points over a window of
``SPEED_WINDOW_STRIDES`` strides centred on each sample (a trial that speeds up, slows down
or starts from standing is judged against its own speed at the time, not the trial's mean),
never below ``MIN_LOCAL_SPEED_FRACTION`` of the whole trial's median. Runs of stance or swing
shorter than ``debounce_s`` are merged into their neighbours (a time, not a sample count:
the trial is on the control step, whatever rate its file had). Where both feet are still
relative to the trunk (every sole point slower than ``STILL_FRACTION`` of the walking speed
for at least ``STANDING_MIN_S``) the person stands: both feet are in stance.

Walking and running leave the ground differently, so the rule has two sets of thresholds
(fractions of the local walking speed) and picks one by what they find:

- **walking**: a foot lands when its heel or toe tip moves backward faster than
  ``SPEED_FRACTION`` = 0.3 of the speed and leaves when both stop moving backward
  (``WALK_OFF_FRACTION`` = 0): a walker's trailing foot slows down while its toe is still
  on the ground (pre-swing: the knee already bends), and a swinging foot never moves backward;
- **running**: a foot lands above ``RUN_ON_FRACTION`` = 0.5 and leaves when both points fall
  below ``RUN_OFF_FRACTION`` = 0.9: a runner's foot retracts toward the ground before it lands
  (on the development run the crossing at 0.3 comes up to 20 ms early) and leaves it still
  moving backward at about the trunk's speed (the follow-through: "stopped moving backward"
  comes up to 90 ms late).

The trial is a run when the running thresholds find a flight phase (no foot down) at least
at half of the hand-overs from one foot to the other; else a walk (walks keep 20–30 % of
double support with the running thresholds, so a walk is never taken for a run; a walk with
almost no double support, a race walk, could be).

Measured against force plates (20 N, matched as ``gaitlab validate`` does) on the real
trials, and on each made to look like other labs' files — resampled to 60–250 Hz, low-passed
at 6 or 12 Hz, played 0.8–1.3× as slow (``tests/stance_variants.py``): the development walk
(1 kHz): events −7, −14, −7, −4 ms, double support 28.8 % against 29.2 %; over the variants
double support 0.2–1.8 points short, events within 20 ms, none extra. The development run
(100 Hz treadmill, 2 m/s): a run, a flight at 5 of 5 hand-overs, events median 6 ms, max
14 ms, stance 46 / 46 % against 46 / 44 % (the walking thresholds imposed: 53 / 55 %, double
support 8 %, events 34 / 86 ms); over the variants events median ≤ 13 ms, max ≤ 24 ms. Not
covered: noisy markerless kinematics (white noise of 1° on every angle at 60 Hz before a 12 Hz
low-pass shortens the double support by up to 5 points), walks and runs of other people.

:func:`load_share` is how the weight passes from the trailing to the leading foot in
double support: halfway between a linear ramp and a half-cosine in time over the double
support (the force plates of a real walk follow it within 0.02 of the share: the leading
foot takes load from the first millisecond, fastest mid-way), 1 on a single stance foot.

Units: m, s; side index 0 = left, 1 = right.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from gaitlab.errors import InputError
from gaitlab.model.body import SIDES, BodySpec
from gaitlab.model.geometry import sole_landmarks
from gaitlab.model.ik import foot_pose
from gaitlab.runlength import true_runs

#: Walking: a foot lands when a sole point moves backward faster than this fraction of the walking speed ...
SPEED_FRACTION = 0.3
#: ... and leaves when both stop moving backward (this fraction).
WALK_OFF_FRACTION = 0.0
#: Running: a foot lands when a sole point moves backward faster than this fraction of the speed ...
RUN_ON_FRACTION = 0.5
#: ... and leaves when its last point falls below this fraction.
RUN_OFF_FRACTION = 0.9
#: Zero-phase low-pass of the sole points' velocities, Hz.
LOWPASS_HZ = 10.0
#: Shortest stance or swing kept, s.
DEBOUNCE_S = 0.05
#: The local walking speed: the median over this many strides around each sample.
SPEED_WINDOW_STRIDES = 2.0
#: The local walking speed is never taken below this fraction of the whole trial's.
MIN_LOCAL_SPEED_FRACTION = 0.25
#: Both feet are still (standing) while every sole point moves slower than this fraction of the walking speed ...
STILL_FRACTION = 0.2
#: ... for at least this long, s.
STANDING_MIN_S = 0.2

WALKING, RUNNING = "walking", "running"


@dataclass(frozen=True)
class StanceTiming:
    """What the foot-velocity rule found (:func:`stance_timing`).

    Attributes
    ----------
    stance : (N, 2) bool [left, right], the masks of the activity found.
    walking_speed_m_s : the whole trial's median backward speed of the sole points, m/s
        (on Wilson's legs: the source's angles, Wilson's segments).
    activity : ``"walking"`` or ``"running"`` (module docstring).
    handovers, flight_handovers : hand-overs from one foot's stance to the other's, and
        those with a flight phase between them, with the running thresholds.
    stride_s : the median stride time (two steps), s; None when the trial has under two steps.
    on_fraction, off_fraction : the thresholds used (fractions of the local walking speed).
    standing_s : (start, stop) spans where both feet stood still, s.
    own_feet : the masks are the source's own feet on its own ground (:func:`stance_from_heights`),
        not the foot-velocity rule (speed and thresholds NaN).
    """

    stance: np.ndarray
    walking_speed_m_s: float
    activity: str
    handovers: int
    flight_handovers: int
    stride_s: float | None
    on_fraction: float
    off_fraction: float
    standing_s: list = field(default_factory=list)
    own_feet: bool = False

    def describe(self) -> str:
        """One line: the rule, the activity and its thresholds."""
        if self.own_feet:
            return f"the source's own feet within {CONTACT_HEIGHT_M * 100:g} cm of its ground ({self.activity})"
        off = ("both stop moving backward" if self.off_fraction == 0
               else f"both fall below {self.off_fraction:.0%} of it")
        rule = (f"a foot lands when its heel or toe tip moves backward faster than {self.on_fraction:.0%} "
                f"of the walking speed relative to the trunk and leaves when {off}")
        flights = f"; a flight phase at {self.flight_handovers} of {self.handovers} hand-overs"
        return f"foot-velocity rule, {self.activity}{flights if self.activity == RUNNING else ''}: {rule}"

    def to_dict(self) -> dict:
        """The report's form (JSON-ready), without the masks."""
        return {"activity": self.activity, "walking_speed_m_s": self.walking_speed_m_s,
                "handovers": self.handovers, "flight_handovers": self.flight_handovers, "stride_s": self.stride_s,
                "on_fraction": self.on_fraction, "off_fraction": self.off_fraction,
                "standing_s": [list(s) for s in self.standing_s], "rule": self.describe()}


def sole_points_m(spec: BodySpec, side: str, q_leg_rad: np.ndarray) -> np.ndarray:
    """(N, 2, 3) heel and toe-tip sole points of one foot, trunk upright at the origin, m."""
    ankle, rotation = foot_pose(spec, side, q_leg_rad, np.zeros(3), np.eye(3))
    landmarks = sole_landmarks(spec)
    heel_x, tip_x = landmarks.heel_x_m, landmarks.tip_x_m
    points = [np.array([x, 0.0, -spec.ankle_height_m]) for x in (heel_x, tip_x)]
    return np.stack([ankle + np.einsum("nij,j->ni", rotation, p) for p in points], axis=1)


def _sole_velocities(spec: BodySpec, q: np.ndarray, dt_s: float, lowpass_hz: float) -> np.ndarray:
    """(N, 2 sides, 2 points, 3) sole-point velocities relative to the trunk, low-passed (zero phase), m/s."""
    from scipy.signal import butter, sosfiltfilt
    sos = butter(2, lowpass_hz, fs=1.0 / dt_s, output="sos")
    padlen = min(len(q) - 1, 3 * (2 * len(sos) + 1))
    return np.stack([sosfiltfilt(sos, np.gradient(sole_points_m(spec, s, q[:, 6 * k:6 * k + 6]), dt_s, axis=0),
                                 axis=0, padlen=padlen) for k, s in enumerate(SIDES)], axis=1)


def _local_speed(backward: np.ndarray, window: int, floor_m_s: float) -> np.ndarray:
    """(N,) the running median of the positive backward speeds (N, 2, 2) over ``window`` samples."""
    import pandas as pd
    n = len(backward)
    flat = np.where(backward > 0, backward, np.nan).reshape(n, -1)
    if window >= n:
        return np.full(n, max(float(np.nanmedian(flat)), floor_m_s))
    per_row = flat.shape[1]
    series = pd.Series(flat.reshape(-1)).rolling(window * per_row, center=True, min_periods=1).median()
    local = series.to_numpy().reshape(n, per_row)[:, per_row // 2]
    return np.maximum(np.nan_to_num(local, nan=floor_m_s), floor_m_s)


def _stride_samples(stance: np.ndarray) -> float | None:
    """Twice the median interval between consecutive touch-downs of alternate feet (samples), or None."""
    starts = sorted((a, k) for k in range(stance.shape[1]) for a, _ in true_runs(stance[:, k]) if a > 0)
    steps = [b[0] - a[0] for a, b in zip(starts, starts[1:]) if a[1] != b[1]]
    return 2.0 * float(np.median(steps)) if steps else None


def handovers(stance: np.ndarray) -> tuple[int, int]:
    """(hand-overs, those with a flight phase): each touch-down after the other foot's stance.

    A hand-over is a stance that starts after the trial's first sample and whose predecessor
    (the stance that started before it) is the other foot's; it has a flight phase when that
    stance ended before this one began.
    """
    runs = sorted((a, b, k) for k in range(stance.shape[1]) for a, b in true_runs(stance[:, k]))
    pairs = [(p, c) for p, c in zip(runs, runs[1:]) if c[2] != p[2] and c[0] > 0]
    return len(pairs), sum(p[1] < c[0] for p, c in pairs)


def _activity(n_handovers: int, n_flights: int) -> str:
    """Running when a flight phase comes at least at half of the hand-overs (and there is one), else walking."""
    return RUNNING if n_handovers and 2 * n_flights >= n_handovers else WALKING


def _hysteresis(fast: np.ndarray, on: np.ndarray, off: np.ndarray) -> np.ndarray:
    """(N, 2) stance from the first sample above ``on`` (N,) to the last above ``off`` (N,).

    Within each run above the lower of the two thresholds: a run that never rises above
    ``on`` is no stance; one that never rises above ``off`` ends where the run does.
    """
    stance = np.zeros(fast.shape, bool)
    low = np.minimum(on, off)
    for k in range(fast.shape[1]):
        for a, b in true_runs(fast[:, k] > low):
            landed = np.flatnonzero(fast[a:b, k] > on[a:b])
            left = np.flatnonzero(fast[a:b, k] > off[a:b])
            end = b if len(left) == 0 or left[-1] < landed[0:1].max(initial=-1) else a + left[-1] + 1
            if len(landed):
                stance[a + landed[0]:end, k] = True
    return stance


def stance_timing(spec: BodySpec, q_rad: np.ndarray, dt_s: float, *, lowpass_hz: float = LOWPASS_HZ,
                  debounce_s: float = DEBOUNCE_S, activity: str | None = None) -> StanceTiming:
    """Stance of a uniformly sampled trial from the foot-velocity rule, walking or running (module docstring).

    Parameters
    ----------
    spec : body (segment lengths, foot geometry), m.
    q_rad : (N, 12) joint angles, rad.
    dt_s : sample step, s.
    lowpass_hz, debounce_s : the velocities' low-pass (Hz) and the shortest stance or swing kept (s).
    activity : ``"walking"`` or ``"running"`` to impose it; None: found (module docstring).
    """
    q = np.asarray(q_rad, float)
    n = len(q)
    if not 0 < lowpass_hz < 0.5 / dt_s:
        raise InputError(f"stance detection: lowpass_hz must be in (0, {0.5 / dt_s:g}) Hz, got {lowpass_hz!r}")
    if activity not in (None, WALKING, RUNNING):
        raise InputError(f"stance detection: activity must be {WALKING!r}, {RUNNING!r} or None, got {activity!r}")
    velocity = _sole_velocities(spec, q, dt_s, lowpass_hz)
    backward = -velocity[..., 0]
    moving_back = backward[backward > 0]
    if len(moving_back) == 0:
        raise InputError("stance detection: no foot ever moves backward relative to the trunk: "
                         "the trial does not walk forward (x forward in gaitlab's convention)")
    speed = float(np.median(moving_back))
    k = max(1, int(round(debounce_s / dt_s)))
    fastest = backward.max(axis=2)  # (N, 2): the faster-backward of heel and toe tip
    stride = _stride_samples(_debounce(fastest > SPEED_FRACTION * speed, k))
    window = n if stride is None else int(round(SPEED_WINDOW_STRIDES * stride))
    local = _local_speed(backward, window, MIN_LOCAL_SPEED_FRACTION * speed)
    still = np.linalg.norm(velocity, axis=-1).max(axis=2) < STILL_FRACTION * speed
    standing = np.zeros(n, bool)
    for a, b in true_runs(still.all(axis=1)):
        if (b - a) * dt_s >= STANDING_MIN_S:
            standing[a:b] = True
    walk = _debounce(_hysteresis(fastest, SPEED_FRACTION * local, WALK_OFF_FRACTION * local) | standing[:, None], k)
    run = _debounce(_hysteresis(fastest, RUN_ON_FRACTION * local, RUN_OFF_FRACTION * local) | standing[:, None], k)
    n_hand, n_flight = handovers(run)
    if activity is None:
        activity = _activity(n_hand, n_flight)
    running = activity == RUNNING
    return StanceTiming(stance=run if running else walk, walking_speed_m_s=speed, activity=activity,
                        handovers=n_hand, flight_handovers=n_flight,
                        stride_s=None if stride is None else stride * dt_s,
                        on_fraction=RUN_ON_FRACTION if running else SPEED_FRACTION,
                        off_fraction=RUN_OFF_FRACTION if running else WALK_OFF_FRACTION,
                        standing_s=[(a * dt_s, b * dt_s) for a, b in true_runs(standing)])


def detect_stance(spec: BodySpec, q_rad: np.ndarray, dt_s: float, *, lowpass_hz: float = LOWPASS_HZ,
                  debounce_s: float = DEBOUNCE_S) -> tuple[np.ndarray, float]:
    """Stance masks (N, 2) and the walking speed (m/s) of a uniformly sampled trial (:func:`stance_timing`)."""
    timing = stance_timing(spec, q_rad, dt_s, lowpass_hz=lowpass_hz, debounce_s=debounce_s)
    return timing.stance, timing.walking_speed_m_s


#: A source foot is on its own ground while its lowest point is at most this high, m.
CONTACT_HEIGHT_M = 0.02


def stance_from_heights(height_m: np.ndarray, dt_s: float, *, contact_height_m: float = CONTACT_HEIGHT_M,
                        debounce_s: float = DEBOUNCE_S) -> np.ndarray:
    """(N, 2) stance masks from a source's own foot heights above its ground (m).

    For sources that carry their own character (the DeepMimic clip: its humanoid's foot boxes
    on its root trajectory): a foot is in stance while its lowest point is within
    ``contact_height_m`` of the ground, runs shorter than ``debounce_s`` merged away. The
    source's contact timing, independent of Wilson's legs. On the clip the raw 2 cm rule gives
    its own 52 % stance and 5 % double support (its feet skim the ground: 1.8–2.1 cm give
    0–11 %); the 50 ms debounce bridges the ~34 ms in which the lifting foot rises just above
    2 cm before its last ~30 ms of contact, so each toe-off comes 63 ms later: 54–55 % stance,
    9 % double support.
    """
    stance = np.asarray(height_m, float) <= contact_height_m
    return _debounce(stance, max(1, int(round(debounce_s / dt_s))))


def _debounce(stance: np.ndarray, k: int) -> np.ndarray:
    stance = stance.copy()
    if k > 1:
        structure = np.ones(k, bool)
        for i in range(stance.shape[1]):
            padded = np.pad(stance[:, i], k, mode="edge")
            padded = ndimage.binary_opening(ndimage.binary_closing(padded, structure), structure)
            stance[:, i] = padded[k:-k]
    return stance


def load_share(stance: np.ndarray) -> np.ndarray:
    """(N, 2) share of the body's load on each foot: 1 in single stance, a smooth ramp in double support.

    In a double support the trailing foot (the one whose stance ends first, or that was in
    stance before) hands over to the other; a double support at the start or the end of the
    trial hands over in the same way. Samples with no foot in stance get 0 (a flight phase).
    """
    st = np.asarray(stance, bool)
    n = len(st)
    share = st.astype(float)
    for a, b in true_runs(st.all(axis=1)):
        before = st[a - 1] if a > 0 else None
        after = st[b] if b < n else None
        if after is not None and not after.all():
            trail = int(np.flatnonzero(~after)[0])  # the foot that leaves
        elif before is not None and not before.all():
            trail = int(np.flatnonzero(before)[0])  # the foot that was alone before
        else:
            trail = 0
        u = (np.arange(a, b) - a + 0.5) / (b - a)
        rise = 0.5 * u + 0.25 * (1.0 - np.cos(math.pi * u))
        share[a:b, 1 - trail] = rise
        share[a:b, trail] = 1.0 - rise
    return share


def source_timing(trial, spec: BodySpec, dt_s: float) -> StanceTiming:
    """Stance timing of a uniformly sampled trial: its own feet when it carries them, else the foot-velocity rule."""
    heights = trial.meta.source_foot_height_m
    if heights is not None and np.shape(heights) == (len(trial.time_s), 2):
        stance = stance_from_heights(heights, dt_s)
        n_hand, n_flight = handovers(stance)
        stride = _stride_samples(stance)
        nan = float("nan")
        return StanceTiming(stance=stance, walking_speed_m_s=nan, activity=_activity(n_hand, n_flight),
                            handovers=n_hand, flight_handovers=n_flight,
                            stride_s=None if stride is None else stride * dt_s, on_fraction=nan, off_fraction=nan,
                            own_feet=True)
    return stance_timing(spec, trial.angles_rad, dt_s)


def source_stance(trial, spec: BodySpec, dt_s: float) -> tuple[np.ndarray, float, str]:
    """Stance masks of a uniformly sampled trial (:func:`source_timing`): the (N, 2) masks, the walking
    speed (m/s, NaN from the source's own feet) and what was used (one line)."""
    timing = source_timing(trial, spec, dt_s)
    return timing.stance, timing.walking_speed_m_s, timing.describe()


__all__ = ["CONTACT_HEIGHT_M", "DEBOUNCE_S", "LOWPASS_HZ", "RUNNING", "RUN_OFF_FRACTION", "RUN_ON_FRACTION",
           "SPEED_FRACTION", "StanceTiming", "WALKING", "detect_stance", "handovers", "load_share", "sole_points_m",
           "source_stance", "source_timing", "stance_from_heights", "stance_timing"]
