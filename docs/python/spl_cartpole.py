# A QR-DQN-style agent with splinerl's spline head on splinerl's CartPole (docs/python.md).
import collections, random, sys
import numpy as np, torch, torch.nn.functional as F
import splinerl
from splinerl.nn import SplineQuantileHead

class Critic(torch.nn.Module):  # features -> one monotone spline quantile function per action
    def __init__(self):
        super().__init__()
        self.body = torch.nn.Sequential(torch.nn.Linear(4, 128), torch.nn.ReLU(), torch.nn.Linear(128, 128), torch.nn.ReLU())
        self.head = SplineQuantileHead(128, num_actions=2, num_bins=8)
    def forward(self, x, tau): return self.head(self.body(x), tau)  # [B, 2, N] quantiles
    def mean(self, x): return self.head.mean(self.body(x))         # [B, 2] exact means

random.seed(0); torch.manual_seed(0)
env, N, gamma, B = splinerl.make_env("CartPole"), 8, 0.99, 32
tau = (torch.arange(N) + 0.5) / N                                  # fixed midpoint fractions
online, target = Critic(), Critic(); target.load_state_dict(online.state_dict())
opt = torch.optim.Adam(online.parameters(), lr=1e-3)
replay, score, step = collections.deque(maxlen=100_000), 0.0, 0
for episode in range(int(sys.argv[1]) if len(sys.argv) > 1 else 300):
    obs, _ = env.reset(seed=episode); done, ret = False, 0.0
    while not done:
        with torch.no_grad(): greedy = int(online.mean(torch.tensor(obs, dtype=torch.float32)[None]).argmax())
        a = random.randrange(2) if random.random() < max(0.05, 1 - step / 10_000) else greedy
        nobs, r, term, trunc, _ = env.step(a); done, ret, step = term or trunc, ret + r, step + 1
        replay.append((obs, a, r, nobs, term)); obs = nobs
        if len(replay) < 1000: continue
        o, a_, r_, o2, t_ = (torch.tensor(np.array(v), dtype=torch.float32) for v in zip(*random.sample(replay, B)))
        with torch.no_grad():                                      # distributional Bellman target [B, N]
            z = r_[:, None] + gamma * (1 - t_[:, None]) * target(o2, tau)[range(B), target.mean(o2).argmax(1)]
        u = z[:, None, :] - online(o, tau)[range(B), a_.long()][:, :, None]  # [B, N, N] TD errors
        loss = ((tau[None, :, None] - (u.detach() < 0).float()).abs() * F.huber_loss(u, torch.zeros_like(u), reduction="none")).sum(1).mean()
        opt.zero_grad(); loss.backward(); opt.step()
        if step % 1000 == 0: target.load_state_dict(online.state_dict())
    score = 0.99 * score + 0.01 * ret                              # the paper's running score (Eq. 19)
    if (episode + 1) % 50 == 0: print(f"episode {episode + 1}: return {ret:.0f}, running score {score:.1f}, steps {step}")
with torch.no_grad(): q = online(torch.zeros(1, 4), tau)[0]
print("quantiles at the upright start state:", [[round(v, 1) for v in row] for row in q.tolist()])
