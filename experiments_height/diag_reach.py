"""Plan-level: why the person's CoM height is out of the plan's reach. Prints the person's ankle heights over
stance (the person's hips + the source legs), Wilson's ankle height, the stance legs' hip-ankle distance
(person's and plan's), and the planned vertical force vs the plates."""
import sys, json, numpy as np, pandas as pd
from dataclasses import replace
import gaitlab.experiments.replay_setup as rs
from gaitlab.experiments.options import ReplayOptions, body_of
from gaitlab.experiments.runner import urdf_for
from gaitlab.model.body import SIDES
from gaitlab.model.ik import leg_link_frames
from gaitlab.rotations import rotate, yaw_matrices
D = "../shared/data/walk_subject11/"
lines = open(D + 'grf_walk.mot').read().splitlines()
h = next(i for i, l in enumerate(lines) if l.strip().lower() == 'endheader')
g = pd.read_csv(D + 'grf_walk.mot', sep=r'\s+', skiprows=h+1)
tp = g.time.values; plates = (g.ground_force_r_vy + g.ground_force_l_vy).values / 840.6
opts = ReplayOptions(trial_path=D + "coordinates.sto", subject_path=D + "subject_walk_armless.osim")
over = json.loads(sys.argv[1]) if len(sys.argv) > 1 else {}
rs.PERSON = replace(rs.PersonSettings(), **over)
params = opts.sim_params
spec, _ = body_of(opts)
trial, source = rs.load_replay_trial(opts, params.dt_s, spec)
spec, person = rs.person_of(opts, spec, source)
params = rs.person_params(params, person)
urdf = urdf_for(spec, rig=True)
q, _ = rs.clip_to_limits(source.angles_rad, source.time_s, trial.source)
source = replace(source, angles_rad=q)
planned, margin = rs.planned_replay_source(trial, source, params.dt_s, opts.lowpass_hz)
plan, ff, model, _ = rs.plan_replay(planned, spec, (), "stance", params, urdf, margin, person)
t = plan.time_s + float(source.meta.time_offset_s)
dt = params.dt_s
w = (t >= 0.55) & (t <= 1.70)
print("spec: thigh+shank", spec.thigh_length_m + spec.shank_length_m, "ankle_height", spec.ankle_height_m,
      "sphere r", spec.sphere_radius_m)
# the person's ankles: hips + pelvis-rotated hip offset + yaw-turned leg
qs = source.angles_rad
yaw = np.arctan2(person.pelvis_rotation[:, 1, 0], person.pelvis_rotation[:, 0, 0]); turn = yaw_matrices(yaw)
for k, side in enumerate(SIDES):
    hip = np.array([0.0, spec.hip_y_m(side), 0.0])
    pos, rot = leg_link_frames(spec, side, qs[:, 6*k:6*k+6], np.zeros(3), np.eye(3))
    hipw = person.hips_m + rotate(person.pelvis_rotation, hip)
    ankle = hipw + rotate(turn, pos[:, 5] - hip)
    dist = np.linalg.norm(ankle - hipw, axis=1)
    st = plan.stance[:, k]
    # plan's
    ppos, _ = leg_link_frames(spec, side, plan.q_rad[:, 6*k:6*k+6], plan.trunk_position_in_world_m, np.eye(3))
    pdist = np.linalg.norm(ppos[:, 5] - ppos[:, 0], axis=1)
    phip = plan.trunk_position_in_world_m + hip
    pdist2 = np.linalg.norm(ppos[:, 5] - phip, axis=1)
    single = st & ~plan.stance[:, 1-k]
    print(f"{side}: person ankle z in stance: pct 5/50/95 {np.percentile(ankle[st,2],[5,50,95]).round(4)}; "
          f"single-stance {np.percentile(ankle[single,2],[5,50,95]).round(4)}")
    print(f"   person hip-ankle dist in single stance max {dist[single].max():.4f}, median {np.median(dist[single]):.4f}; "
          f"plan {pdist2[single].max():.4f} / {np.median(pdist2[single]):.4f}")
    print(f"   person hip z (stance side) single stance max {hipw[single,2].max():.4f}; plan hip z max {phip[single,2].max():.4f}")
    print(f"   plan ankle z in single stance pct 5/50/95 {np.percentile(ppos[single,5,2],[5,50,95]).round(4)}")
pc = np.asarray(plan.person_com_m); zc = ff.com_in_world_m[:, 2]
print(f"CoM z: person mean {pc[w,2].mean():.4f} ptp {np.ptp(pc[w,2]):.4f}; plan mean {zc[w].mean():.4f} ptp {np.ptp(zc[w]):.4f}; "
      f"diff RMS(mean removed) {1000*np.std((zc-pc[:,2])[w]):.1f} mm")
print(f"hips z: person mean {person.hips_m[w,2].mean():.4f} ptp {np.ptp(person.hips_m[w,2]):.4f}; plan trunk mean "
      f"{plan.trunk_position_in_world_m[w,2].mean():.4f} ptp {np.ptp(plan.trunk_position_in_world_m[w,2]):.4f}")
bw = model.body_mass_kg * 9.81
tot = ff.foot_force_in_world_n[:, :, 2].sum(axis=1) / bw
p = np.interp(t[w], tp, plates)
print(f"plan total vs plates r {np.corrcoef(tot[w], p)[0,1]:.3f}, RMS {np.sqrt(np.mean((tot[w]-p)**2)):.3f}, max {tot[w].max():.2f}")
np.savez("/tmp/height/diag.npz", t=t, pc=pc, zc=zc, trunk=plan.trunk_position_in_world_m, stance=plan.stance, tot=tot,
         hips=person.hips_m)
# time series around double support: each leg's ankle z (person vs plan), hip-ankle distances
out = {}
for k, side in enumerate(SIDES):
    hip = np.array([0.0, spec.hip_y_m(side), 0.0])
    pos, rot = leg_link_frames(spec, side, qs[:, 6*k:6*k+6], np.zeros(3), np.eye(3))
    hipw = person.hips_m + rotate(person.pelvis_rotation, hip)
    ankle = hipw + rotate(turn, pos[:, 5] - hip)
    ppos, _ = leg_link_frames(spec, side, plan.q_rad[:, 6*k:6*k+6], plan.trunk_position_in_world_m, np.eye(3))
    out[side] = (ankle, np.linalg.norm(ankle - hipw, axis=1), ppos[:, 5], np.linalg.norm(ppos[:, 5] - plan.trunk_position_in_world_m - hip, axis=1), hipw)
for tt in (0.80, 0.84, 0.88, 0.92, 0.96, 1.0, 1.2, 1.38, 1.42, 1.46, 1.50, 1.54, 1.58):
    i = int(np.argmin(abs(t - tt)))
    s = " ".join(f"{side}: ankle z pers {1000*out[side][0][i,2]:.1f} plan {1000*out[side][2][i,2]:.1f} | dist pers {1000*out[side][1][i]:.1f} plan {1000*out[side][3][i]:.1f} | hipz pers {1000*out[side][4][i,2]:.1f}" for side in SIDES)
    print(f"t {tt:.2f} st {plan.stance[i].astype(int)} trunk z {1000*plan.trunk_position_in_world_m[i,2]:.1f} {s}")
print(plan.report.get("person_height"))
from gaitlab.motion.retarget.person import sole_depth_m
dep = sole_depth_m(spec, plan)
for k, side in enumerate(SIDES):
    m = plan.stance[:, k] & w
    print(f"{side}: stance sole depth mm: mean {1000*dep[m,k].mean():.1f}, min {1000*dep[m,k].min():.1f}, max {1000*dep[m,k].max():.1f}, loaded-weighted RMS {1000*np.sqrt(np.sum(plan.load_share[m,k]*dep[m,k]**2)/np.sum(plan.load_share[m,k])):.1f}")
from gaitlab.model import ACTUATED_JOINTS
M = model.body_mass_kg
print("ff peaks N·m/kg: " + ", ".join(f"{j} {np.abs(ff.tau_nm[w, ACTUATED_JOINTS.index(j)]).max()/M:.2f}" for j in ("l_hip_pitch", "r_hip_pitch", "l_knee", "r_knee", "l_ankle_pitch", "r_ankle_pitch")))
qdd = np.gradient(np.gradient(plan.q_rad, dt, axis=0), dt, axis=0)
print("plan qdd RMS rad/s2 in window: " + ", ".join(f"{j} {np.sqrt(np.mean(qdd[w, ACTUATED_JOINTS.index(j)]**2)):.0f}" for j in ("l_hip_pitch", "r_hip_pitch", "l_knee", "r_knee", "l_ankle_pitch", "r_ankle_pitch")))
