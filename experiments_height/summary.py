"""One line per Done-when quantity of a validated run (right / left)."""
import sys, json
run = sys.argv[1]
v = json.load(open(run + "/validation.json")); m = json.load(open(run + "/metrics.json"))
rl = lambda d: f"{d['right']:.3f} / {d['left']:.3f}"
out = []
for j, jd in v["joint_moments"]["joints"].items():
    if j == "hip_rotation":
        continue
    out.append(f"{j}: r {jd['right']['r']:.2f} / {jd['left']['r']:.2f}, peak {jd['right']['peak_ratio']:.2f} / {jd['left']['peak_ratio']:.2f}")
out.append("frame " + " / ".join(f"{x:.2f}" for x in v["frame_residuals"]["moment_rms_nm_per_kg"]))
out.append("fore-aft r " + rl(v["fore_aft_grf_correlation"]) + "; CoP mm " + rl(v["cop_progression_rms_mm"]))
out.append("vGRF r " + rl(v["vgrf_correlation"]) + f"; events {v['event_abs_error_ms_median']:.0f} / {v['event_abs_error_ms_max']:.0f} ms, missed {v['events_missed']} extra {v['events_extra']}")
out.append(f"DS {v['double_support_pct']['sim']:.1f} vs {v['double_support_pct']['plates']:.1f}; peak vGRF {m['quality']['peak_vertical_force_bw']:.2f} BW; joints at limit {m['quality']['joints_at_limit']}; spurious {m['quality']['spurious_contacts']}")
print("\n".join(out))
