"""The discrete-MDP objectives in torch (float64), differentiated by autograd (checks :mod:`.mdp`)."""

from __future__ import annotations

import numpy as np
import torch

from mimic.policies.goal_ioc.mdp import GridMDP

NEG = -1e4  # stands for log 0


def objective_t(
    mdp: GridMDP, theta: torch.Tensor, paths: list[np.ndarray], goal_sets: np.ndarray, goal_index: np.ndarray,
    kind: str, fractions: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0),
) -> torch.Tensor:  # fmt: skip
    """Soft value iteration (logsumexp) and the telescoped likelihood, as in :func:`.mdp.objective`."""
    phi = torch.as_tensor(mdp.phi, dtype=torch.float64)
    r = phi @ theta
    T = max(len(p) for p in paths) - 1
    G, S = len(goal_sets), mdp.n_states
    nbr = torch.as_tensor(mdp.nbr)
    # log 0 as a large finite number: exp(−1e4) is 0 in float64, and gradients stay finite
    mask = torch.where(torch.as_tensor(mdp.valid), 0.0, NEG).to(torch.float64)
    last = torch.full((G, S), NEG, dtype=torch.float64)
    last = last.index_put((torch.arange(G), torch.as_tensor(goal_sets)), r[torch.as_tensor(goal_sets)])
    Vs = [last]
    for _ in range(T):
        Vs.append(r[None] + torch.logsumexp(Vs[-1][:, nbr] + mask, dim=-1))
    V = torch.stack(Vs[::-1])  # (T+1, G, S)
    terms, n_terms = [], 0
    for path, gi in zip(paths, goal_index, strict=True):
        off = T - (len(path) - 1)
        rp = r[torch.as_tensor(path)]
        R = torch.cat([torch.zeros(1, dtype=torch.float64), torch.cumsum(rp[:-1], 0)])
        Vt = V[off + torch.arange(len(path)), :, torch.as_tensor(path)]
        ll = R[:, None] + Vt - Vt[:1]
        if kind == "trajectory":
            terms.append(ll[-1, gi])
            n_terms += len(path) - 1
            continue
        for t in sorted({max(1, round(f * (len(path) - 1))) for f in fractions}):
            terms.append(ll[t, gi] - torch.logsumexp(ll[t], 0))
            n_terms += 1
    return torch.stack(terms).sum() / n_terms
