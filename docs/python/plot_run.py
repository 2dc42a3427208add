# A trained run's learning curve and its critic's quantile functions, from a notebook or a
# script (docs/python.md). Usage: plot_run.py RUN_DIR OUT.png [latest|best]
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
import splinerl

run = splinerl.load_run(sys.argv[1], checkpoint=sys.argv[3] if len(sys.argv) > 3 else "latest")
tau = np.linspace(0, 1, 201)
states = {"upright, at rest": [0, 0, 0, 0], "pole falling right": [0, 0.5, 0.1, 0.5]}
fig, (ax0, ax1) = plt.subplots(1, 2, figsize=(11, 4))
ep = run.episodes
ax0.plot(ep["episode"], ep["return"], lw=0.5, alpha=0.4, label="return")
ax0.plot(ep["episode"], ep["running_score"], label="running score (Eq. 19)")
if run.evals is not None:
    ax0.plot(run.evals["episode"], run.evals["mean_return"], "o-", ms=3, label="greedy evaluation")
ax0.set(xlabel="episode", title=f"{run.config['head']['kind'].upper()} on {run.env_name}, seed {run.config['run']['seed']}")
ax0.legend()
for (name, obs), style in zip(states.items(), ["-", "--"]):
    q = run.quantiles(obs, tau)  # [actions, len(tau)]
    for a in range(q.shape[0]):
        ax1.plot(tau, q[a], style, label=f"{name}: action {a} (mean {run.values(obs)[a]:.1f})")
ax1.set(xlabel="tau", ylabel="return quantile", title=f"critic of the {run.checkpoint} checkpoint (episode {run.episode})")
ax1.legend(fontsize=8)
fig.tight_layout()
fig.savefig(sys.argv[2], dpi=110)
print(f"wrote {sys.argv[2]}: {len(ep)} episodes, final running score {ep['running_score'][-1]:.1f}; "
      f"{run.checkpoint} checkpoint at episode {run.episode}")
