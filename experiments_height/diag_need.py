"""Plan-level: where the trunk moved onto the person's CoM height puts a leg beyond reach (mm beyond limit - soft)."""
import sys, json, numpy as np
from dataclasses import replace
import gaitlab.experiments.replay_setup as rs
import gaitlab.motion.retarget.person as P
from gaitlab.model.body import SIDES
from gaitlab.model.ik import leg_link_frames, whole_body_com_in_world
cap = {}
orig = P.person_height
def spy(plan, spec, reach, share, lowpass_hz, **kw):
    from scipy.signal import butter, sosfiltfilt
    n = len(plan.time_s); eye = np.broadcast_to(np.eye(3), (n, 3, 3)); trunk = plan.trunk_position_in_world_m
    sos = butter(2, lowpass_hz, fs=1.0 / plan.dt_s, output="sos")
    diff = np.asarray(plan.person_com_m)[:, 2] - whole_body_com_in_world(spec, plan.q_rad, trunk, eye, plan.toe_rad)[:, 2]
    dz = share * sosfiltfilt(sos, diff - diff.mean())
    cap["dz"] = dz; cap["t"] = plan.time_s; cap["stance"] = plan.stance; cap["share"] = plan.load_share
    for k, side in enumerate(SIDES):
        pos, _ = leg_link_frames(spec, side, plan.q_rad[:, 6*k:6*k+6], trunk, eye)
        hip = trunk + [0, spec.hip_y_m(side), 0]
        d0 = np.linalg.norm(pos[:, 5] - hip, axis=1)
        d1 = np.linalg.norm(pos[:, 5] - hip - dz[:, None] * [0, 0, 1], axis=1)
        cap[side] = (d0 - reach.limit + reach.soft, d1 - reach.limit + reach.soft)
    return orig(plan, spec, reach, share, lowpass_hz, **kw)
P.person_height = spy
sys.argv = [sys.argv[0], json.dumps({"height_share": 1.0, "height_lowpass_hz": 12})]
exec(open("experiments_height/diag_reach.py").read().split("t = plan.time_s")[0])
import matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
t = cap["t"]; fig, ax = plt.subplots(2, 1, figsize=(11, 7), sharex=True)
ax[0].plot(t, 1000 * cap["dz"], label="dz (mm)")
for k, side in enumerate(SIDES):
    ax[1].plot(t, 1000 * cap[side][0], label=f"{side} before (mm beyond)"); ax[1].plot(t, 1000 * cap[side][1], label=f"{side} after")
    ax[1].fill_between(t, -60 - 5 * k, -57 - 5 * k, where=cap["stance"][:, k])
ax[1].axhline(0, color="k"); ax[1].set_ylim(-70, 20); ax[0].legend(); ax[1].legend(); ax[0].grid(); ax[1].grid()
plt.savefig("/tmp/height/need.png", dpi=80)
