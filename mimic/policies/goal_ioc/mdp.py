"""The discrete case: MaxEnt IRL on a tabular MDP with goal-conditioned terminal states (thesis §3.2.3, §3.3).

Deterministic transitions given as a neighbour table ``nbr`` (S, A) with a validity mask (an
action is "move to that neighbour"; a self-loop is "stay"). Reward ``r(s) = θ · φ(s)`` (eq. 3.6).
For goal g and horizon T the trajectory must end in g (``s_T = g``, eq. 3.6 restricted to paths
a → b of Lemma 3.2.2). Soft value iteration, for every goal at once::

    V_T(s) = r(s) + log 1[s = g]
    V_τ(s) = r(s) + log Σ_a exp V_{τ+1}(nbr(s, a))          (log Z of the paths s → g)
    π_τ(a | s) = exp(V_{τ+1}(nbr(s, a)) − V_τ(s) + r(s))

A trajectory of ``n`` states uses steps ``τ(t) = T − (n − 1) + t`` (time invariance). Telescoping::

    log P(s_{0:t} | g) = Σ_{t'<t} r(s_t') + V_{τ(t)}(s_t) − V_{τ(0)}(s_0)

and (Lemma 3.3.1, reward form) ``∇_θ log P(s_{0:t} | g) = φ(s_{0:t−1}) + E[φ(S_{t→g})] − E[φ(S_{0→g})]``
with ``∂V_τ(s)/∂θ`` the expected features of the remaining path from s. The goal posterior uses a
uniform prior (eq. 3.4). Expected features over all samples and goals come from one forward pass
of injected state-visitation weights per goal: O(|G| |S| |A| T) per gradient (thesis §3.3.3).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.errors import SolverError


@dataclass(frozen=True)
class GridMDP:
    """A 4-connected grid with a stay action; ``phi`` (S, F) state features."""

    nbr: np.ndarray  # (S, A) next state of each action
    valid: np.ndarray  # (S, A) bool: the action exists
    phi: np.ndarray  # (S, F) state features

    @property
    def n_states(self) -> int:
        return len(self.nbr)

    @classmethod
    def grid(cls, width: int, height: int, phi: np.ndarray) -> GridMDP:
        S = width * height
        nbr, valid = np.zeros((S, 5), int), np.zeros((S, 5), bool)
        for s in range(S):
            x, y = s % width, s // width
            for a, (dx, dy) in enumerate(((0, 0), (1, 0), (-1, 0), (0, 1), (0, -1))):
                nx, ny = x + dx, y + dy
                if 0 <= nx < width and 0 <= ny < height:
                    nbr[s, a], valid[s, a] = ny * width + nx, True
                else:
                    nbr[s, a] = s
        if phi.shape[0] != S:
            raise SolverError(f"phi has {phi.shape[0]} rows, the {width}×{height} grid has {S} states")
        return cls(nbr, valid, phi)


def soft_values(mdp: GridMDP, theta: np.ndarray, goals: np.ndarray, T: int) -> np.ndarray:
    """``V`` (T+1, G, S), −inf where the goal cannot be reached in the remaining steps."""
    r = mdp.phi @ theta
    G, S = len(goals), mdp.n_states
    V = np.full((T + 1, G, S), -np.inf)
    V[T, np.arange(G), goals] = r[goals]
    mask = np.where(mdp.valid, 0.0, -np.inf)
    for tau in range(T - 1, -1, -1):
        nxt = V[tau + 1][:, mdp.nbr] + mask  # (G, S, A)
        m = nxt.max(-1)
        finite = np.isfinite(m)
        lse = np.full_like(m, -np.inf)
        lse[finite] = m[finite] + np.log(np.exp(nxt[finite] - m[finite][:, None]).sum(-1))
        V[tau] = r[None] + lse
    return V


def prefix_loglik(mdp: GridMDP, theta: np.ndarray, V: np.ndarray, path: np.ndarray) -> np.ndarray:
    """``log P(s_{0:t} | g)`` (n, G) for every prefix of a state path (n,)."""
    T = V.shape[0] - 1
    off = T - (len(path) - 1)
    if off < 0:
        raise SolverError(f"path of {len(path)} states is longer than the horizon {T} + 1")
    r = mdp.phi[path] @ theta
    R = np.concatenate([[0.0], np.cumsum(r[:-1])])
    Vt = V[off + np.arange(len(path)), :, path]  # (n, G)
    with np.errstate(invalid="ignore"):
        return R[:, None] + Vt - Vt[:1]


def _posterior(ll: np.ndarray) -> np.ndarray:
    m = ll.max(-1, keepdims=True)
    return ll - (m + np.log(np.exp(ll - m).sum(-1, keepdims=True)))


def objective(
    mdp: GridMDP, theta: np.ndarray, paths: list[np.ndarray], goal_sets: np.ndarray, goal_index: np.ndarray,
    kind: str, fractions: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0),
) -> tuple[float, np.ndarray]:  # fmt: skip
    """``(J, ∂J/∂θ)``: mean trajectory log-likelihood per step, or mean goal log-posterior."""
    T = max(len(p) for p in paths) - 1
    V = soft_values(mdp, theta, goal_sets, T)
    G, S = len(goal_sets), mdp.n_states
    inj = np.zeros((T + 1, G, S))
    grad_obs = np.zeros(len(theta))
    J, n_terms = 0.0, 0
    for path, gi in zip(paths, goal_index, strict=True):
        ll = prefix_loglik(mdp, theta, V, path)
        ends = (
            [len(path) - 1]
            if kind == "trajectory"
            else sorted({max(1, round(f * (len(path) - 1))) for f in fractions})
        )
        for t in ends:
            if kind == "trajectory":
                J, w = J + ll[t, gi], np.eye(G)[gi]
            else:
                lp = _posterior(ll[t])
                J, w = J + lp[gi], np.eye(G)[gi] - np.exp(lp)
            off = T - (len(path) - 1)
            inj[off + t, :, path[t]] += w
            inj[off, :, path[0]] -= w
            grad_obs += w.sum() * mdp.phi[path[:t]].sum(0)
            n_terms += len(path) - 1 if kind == "trajectory" else 1
    return J / n_terms, (grad_obs + expected_features(mdp, theta, V, inj)) / n_terms


def expected_features(mdp: GridMDP, theta: np.ndarray, V: np.ndarray, inj: np.ndarray) -> np.ndarray:
    """``Σ_τ Σ_g Σ_s D_τ,g(s) φ(s)`` for visitation weights injected at (τ, g, s) and pushed forward."""
    r = mdp.phi @ theta
    T = V.shape[0] - 1
    G, S = V.shape[1], V.shape[2]
    D = inj[0].copy()
    total = np.zeros(len(theta))
    for tau in range(T):
        total += (D.sum(0) @ mdp.phi) if G else 0.0
        with np.errstate(invalid="ignore"):
            logpi = V[tau + 1][:, mdp.nbr] - (V[tau] - r[None])[:, :, None]  # (G, S, A)
        pi = np.where(mdp.valid[None] & np.isfinite(logpi), np.exp(logpi), 0.0)
        flow = D[:, :, None] * pi  # (G, S, A)
        D = np.zeros((G, S))
        for g in range(G):
            D[g] = np.bincount(mdp.nbr.ravel(), weights=flow[g].ravel(), minlength=S)
        D += inj[tau + 1]
    return total + D.sum(0) @ mdp.phi


def sample_path(
    mdp: GridMDP, theta: np.ndarray, V: np.ndarray, g: int, start: int, n: int, rng: np.random.Generator
) -> np.ndarray:
    """A path of ``n`` states from ``start`` to goal column ``g`` under the soft policy."""
    T = V.shape[0] - 1
    r = mdp.phi @ theta
    s, path = start, [start]
    for t in range(n - 1):
        tau = T - (n - 1) + t
        logpi = V[tau + 1, g, mdp.nbr[s]] - (V[tau, g, s] - r[s])
        p = np.where(mdp.valid[s], np.exp(logpi), 0.0)
        s = int(mdp.nbr[s, rng.choice(len(p), p=p / p.sum())])
        path.append(s)
    return np.array(path)


def fit(
    mdp: GridMDP, theta: np.ndarray, paths: list[np.ndarray], goal_sets: np.ndarray, goal_index: np.ndarray,
    kind: str, iters: int = 100, lr: float = 0.05,
) -> tuple[np.ndarray, list[float]]:  # fmt: skip
    """Adam ascent (momentum + adaptive step) on ``J``; returns θ and the curve."""
    m, v = np.zeros_like(theta), np.zeros_like(theta)
    curve = []
    for k in range(1, iters + 1):
        J, g = objective(mdp, theta, paths, goal_sets, goal_index, kind)
        curve.append(J)
        m = 0.9 * m + 0.1 * g
        v = 0.999 * v + 0.001 * g * g
        theta = theta + lr * (m / (1 - 0.9**k)) / (np.sqrt(v / (1 - 0.999**k)) + 1e-8)
    return theta, curve
