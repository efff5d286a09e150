import sys, pandas as pd, numpy as np, matplotlib; matplotlib.use("Agg"); import matplotlib.pyplot as plt
lines = open('../shared/data/walk_subject11/grf_walk.mot').read().splitlines()
h = next(i for i, l in enumerate(lines) if l.strip().lower() == 'endheader')
g = pd.read_csv('../shared/data/walk_subject11/grf_walk.mot', sep=r'\s+', skiprows=h+1)
fig, ax = plt.subplots(len(sys.argv) - 2, 1, figsize=(11, 3.2 * (len(sys.argv) - 2)), sharex=True, squeeze=False)
for a, run in zip(ax[:, 0], sys.argv[2:]):
    d = pd.read_parquet(run + '/signals.parquet'); t = d.trial_time_s.values; bw = 84.685 * 9.81
    for side, c in (("l", "b"), ("r", "r")):
        a.plot(t, d[f"normal_force_{side}_n"] / bw, c, label=f"sim {side}")
        a.plot(t, d[f"plan_normal_force_{side}_n"] / bw, c + "--", label=f"plan {side}")
        a.plot(g.time, g[f"ground_force_{side}_vy"] / 840.6, c + ":", label=f"plates {side}")
    a.set_xlim(0.5, 1.75); a.grid(); a.set_title(run); a.legend(fontsize=7, ncol=3)
plt.tight_layout(); plt.savefig(sys.argv[1], dpi=75)
