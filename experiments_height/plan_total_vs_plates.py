import sys, pandas as pd, numpy as np
lines = open('../shared/data/walk_subject11/grf_walk.mot').read().splitlines()
h = next(i for i, l in enumerate(lines) if l.strip().lower() == 'endheader')
g = pd.read_csv('../shared/data/walk_subject11/grf_walk.mot', sep=r'\s+', skiprows=h+1)
tp = g.time.values; plates = (g.ground_force_r_vy + g.ground_force_l_vy).values / 840.6
d = pd.read_parquet(sys.argv[1] + '/signals.parquet')
t = d.trial_time_s.values; bw = 84.685 * 9.81
plan = (d.plan_normal_force_l_n + d.plan_normal_force_r_n).values / bw
sim = (d.normal_force_l_n + d.normal_force_r_n).values / bw
w = (t >= 0.55) & (t <= 1.70)
p = np.interp(t[w], tp, plates)
print(f"total vertical in window: plan vs plates r {np.corrcoef(plan[w], p)[0,1]:.3f}, RMS {np.sqrt(np.mean((plan[w]-p)**2)):.3f} BW, plan max {plan[w].max():.2f} min {plan[w].min():.2f}; plates max {p.max():.2f} min {p.min():.2f}; sim max {sim[w].max():.2f} min {sim[w].min():.2f}, sim vs plates r {np.corrcoef(sim[w], p)[0,1]:.3f}")
