"""Replay plans shared by the retarget and feed-forward tests, and the planned feet's kinematics.

Plans are cached per process (each takes about a second): the embedded DeepMimic clip over
two cycles, the development walk with force plates (None when ../shared/data is absent) and
a synthetic straight walk that is consistent with Wilson's own legs.

:func:`planned_feet` recomputes, from a plan alone, where its feet are (Wilson's leg FK with
the plan's trunk path and toe angles) and where the loaded-foot model says a planted foot
should be (gaitlab.model.foot_contact with the plan's pitch and the load the retarget plans
with: M (c̈ + g) of the plan's CoM, low-passed at LOAD_LOWPASS_HZ, shared by the load share;
the loaded-sphere count smoothed over SINK_SMOOTHING_S as the retarget does).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
from scipy import ndimage
from scipy.signal import butter, sosfiltfilt
from scipy.spatial.transform import Rotation

from gaitlab.model.body import SIDES, BodySpec
from gaitlab.model.dynamics import BodyModel
from gaitlab.model.foot_contact import loaded_spheres, stance_foot_offset
from gaitlab.model.ik import leg_link_frames
from gaitlab.motion.retarget.pipeline import LOAD_LOWPASS_HZ, SINK_SMOOTHING_S, ReplayPlan, RetargetParams, retarget
from gaitlab.runlength import true_runs as runs

SPEC = BodySpec(name="wilson")
DT = 0.001
REPO = Path(__file__).resolve().parents[1]
DEV_COORDINATES = REPO.parent / "shared" / "data" / "walk_subject11" / "coordinates.sto"
PARAMS = RetargetParams()


@lru_cache(maxsize=1)
def rig_model() -> BodyModel:
    return BodyModel(REPO / "urdf" / "wilson_rig.urdf", rig=True)


def held_crouch(sim, spec, params, q0, n_steps: int):
    """A rig-held crouch in ``sim`` (feet flat at posture ``q0``, its standing feed-forward, held 0.3 s to settle):
    (trunk origin (3,) m, feed-forward torques (14,) N·m, its force map (12, 3), the trunk feedback holding the
    trunk's CoM where it settled over ``n_steps``)."""
    from gaitlab.model.contact import ContactModel
    from gaitlab.model.geometry import link_coms_m
    from gaitlab.motion.feedforward import standing_feedforward
    from gaitlab.sim.feedback import TrunkFeedback
    sim.set_posture(q0)
    trunk0 = sim.trunk_origin_in_world_m()
    tau0, _, jacobian_t = standing_feedforward(rig_model(), spec, q0, trunk0, ContactModel())
    sim.hold(q0, 0.3, tau0)
    trunk_com = sim.trunk_origin_in_world_m() + np.array(link_coms_m(spec)["trunk"])
    law = TrunkFeedback(np.tile(trunk_com, (n_steps, 1)), np.zeros((n_steps, 3)),
                        np.tile(jacobian_t, (n_steps, 1, 1)), np.asarray(params.trunk_stiffness_n_m, float),
                        np.asarray(params.trunk_damping_n_s_m, float))
    return trunk0, tau0, jacobian_t, law


def com_fn(q, toe, trunk):
    from gaitlab.motion.feedforward import planned_com
    return planned_com(rig_model(), q, toe, trunk)


@lru_cache(maxsize=None)
def clip_trial():
    from gaitlab.motion.trials.loaders import default_trial
    from gaitlab.motion.trials.resample import resample
    return resample(default_trial(), DT, n_cycles=2)


@lru_cache(maxsize=None)
def walk_trial():
    """The development walk resampled at 1 ms, or None when the data is absent."""
    if not DEV_COORDINATES.is_file():
        return None
    from gaitlab.motion.trials.loaders import load_trial
    from gaitlab.motion.trials.resample import resample
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # its locked subtalar columns warn
        return resample(load_trial(DEV_COORDINATES), DT)


@lru_cache(maxsize=None)
def synthetic_walk():
    """A straight walk planned for Wilson (ZMP preview control, feet flat, swing feet moving
    forward from lift-off: no vertical-only lift), its steady strides as a joint-angle trial.

    Returns (trial, walk plan, first sample): the source trunk path and footholds are known.
    """
    from gaitlab.motion.trials.trial import JointTrial
    from gaitlab.motion.pattern.walk import plan_walk, steady_stride_window_s
    walk = plan_walk(SPEC, pattern="preview", steps=8, vertical_fraction=0.0, feet="flat")
    start, stop = np.searchsorted(walk.time_s, steady_stride_window_s(walk))
    q = walk.q_rad[start:stop]
    return JointTrial(np.arange(len(q)) * DT, q, "synthetic:preview-walk"), walk, int(start)


@lru_cache(maxsize=None)
def plan_of(name: str, sagittal: bool = False) -> ReplayPlan | None:
    trial = {"clip": clip_trial, "walk": walk_trial, "synthetic": lambda: synthetic_walk()[0]}[name]()
    if trial is None:
        return None
    return retarget(trial, SPEC, rig_model().body_mass_kg, com_fn, params=PARAMS, sagittal=sagittal)


@dataclass(frozen=True)
class PlannedFoot:
    """One planned foot along a plan (world frame)."""

    positions: np.ndarray  # (N, 7, 3) leg link frames (ankle = 5, toe link = 6)
    rotations: np.ndarray  # (N, 7, 3, 3)
    implied_foothold: np.ndarray  # (N, 3) the ankle minus where the loaded-foot model puts it over its foothold
    planned_toe_rad: np.ndarray  # (N,) the loaded-foot model's toe angle
    hip_ankle_m: np.ndarray  # (N,) hip-ankle distance
    heel_centre: np.ndarray  # (N, 3)
    lowest_foot_m: np.ndarray  # (N,) lowest sphere bottom of the foot link
    lowest_toe_m: np.ndarray  # (N,) lowest sphere bottom of the toe link


def planned_load_n(plan: ReplayPlan) -> np.ndarray:
    """(N, 2) the vertical load each foot is planned with (module docstring), N."""
    model = rig_model()
    com = com_fn(plan.q_rad, plan.toe_rad, plan.trunk_position_in_world_m)
    vertical = model.body_mass_kg * (np.gradient(np.gradient(com[:, 2], plan.dt_s), plan.dt_s) + PARAMS.gravity_m_s2)
    sos = butter(2, LOAD_LOWPASS_HZ, fs=1.0 / plan.dt_s, output="sos")
    n = len(vertical)
    smooth = sosfiltfilt(sos, np.clip(vertical, 0.0, None), padlen=min(n - 1, int(3.0 / (LOAD_LOWPASS_HZ * plan.dt_s))))
    return plan.load_share * np.clip(smooth, 0.0, None)[:, None]


def planned_feet(plan: ReplayPlan) -> dict[str, PlannedFoot]:
    load = planned_load_n(plan)
    out = {}
    for k, side in enumerate(SIDES):
        q_leg = plan.q_rad[:, 6 * k:6 * k + 6]
        positions, rotations = leg_link_frames(SPEC, side, q_leg, plan.trunk_position_in_world_m, np.eye(3),
                                               plan.toe_rad[:, k])
        pitch = plan.pitch_rad[:, k]
        spheres = loaded_spheres(SPEC, pitch)
        width = max(1, int(round(SINK_SMOOTHING_S / plan.dt_s)))
        for a, b in runs(plan.stance[:, k]):
            for _ in range(2):
                spheres[a:b] = ndimage.uniform_filter1d(spheres[a:b], width, mode="nearest")
        foot = stance_foot_offset(SPEC, pitch, load[:, k], contact=PARAMS.contact,
                                  flat_progress=plan.flat_progress[:, k], spheres=spheres)
        heading = Rotation.from_euler("z", plan.heading_rad[:, k:k + 1]).as_matrix()
        offset = np.einsum("nij,nj->ni", heading, foot.ankle_offset_m)
        implied = positions[:, 5] - offset - np.array([0.0, 0.0, SPEC.ankle_height_m])
        hip = plan.trunk_position_in_world_m + np.array([0.0, SPEC.hip_y_m(side), 0.0])
        medial = -1.0 if side == "l" else 1.0
        z_foot, z_toe, heel = [], [], None
        for sphere in SPEC.spheres:
            link = 6 if sphere.on_toe else 5
            local = np.array([sphere.x_m, medial * sphere.medial_m, 0.0 if sphere.on_toe else SPEC.sphere_center_z_m])
            centre = positions[:, link] + np.einsum("nij,j->ni", rotations[:, link], local)
            (z_toe if sphere.on_toe else z_foot).append(centre[:, 2] - SPEC.sphere_radius_m)
            if sphere.switch == "heel":
                heel = centre
        out[side] = PlannedFoot(positions, rotations, implied, foot.toe_rad,
                                np.linalg.norm(positions[:, 5] - hip, axis=1), heel,
                                np.min(z_foot, axis=0), np.min(z_toe, axis=0))
    return out


def reach_shortening_m(hip_ankle_m: np.ndarray, params: RetargetParams = PARAMS) -> np.ndarray:
    """How much the retarget's leg IK shortened a leg to reach a planned hip-ankle distance, m.

    The IK saturates a demanded distance d beyond ``knee = limit − soft`` to
    ``limit − soft·exp(−(d − knee)/soft)`` (limit: full extension less ``reach_margin_m``);
    inverted, a planned leg at distance e was asked for ``knee − soft·ln((limit − e)/soft)``.
    """
    limit = SPEC.thigh_length_m + SPEC.shank_length_m - params.reach_margin_m
    soft = params.soft_reach_m
    e = np.asarray(hip_ankle_m, float)
    room = np.clip(limit - e, 1e-12, None)
    demanded = np.where(e > limit - soft, limit - soft - soft * np.log(room / soft), e)
    return demanded - e
