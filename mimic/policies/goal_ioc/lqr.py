"""Maximum-causal-entropy (soft) LQR for goal-directed reaching: thesis eq. 3.1-3.3, 3.12-3.15.

Reconstruction (thesis §3.2.4 and Monfort, Liu & Ziebart, "Intent prediction and trajectory
forecasting via predictive inverse linear-quadratic regulation", AAAI 2015):

State (eq. 3.13), action (eq. 3.14), goal state (eq. 3.15)::

    s = [x y z vx vy vz ax ay az 1]          (10; metres, m/s, m/s², constant 1)
    a = [vx vy vz]                           (3; the velocity commanded for the next step)
    s_g = [x_g y_g z_g 0 0 0 0 0 0 0]

Dynamics (eq. 3.1 with ε_t = 0): the action *is* the next velocity, so with time step ``dt``::

    p_{t+1} = p_t + dt·a_t,   v_{t+1} = a_t,   acc_{t+1} = (a_t − v_t)/dt,   1 → 1

i.e. ``s_{t+1} = A s_t + B a_t`` with ``A[POS,POS] = I``, ``A[ACC,VEL] = −I/dt``, ``A[ONE,ONE] = 1``
and ``B[POS] = dt·I``, ``B[VEL] = I``, ``B[ACC] = I/dt``. These dynamics are deterministic, so a
trajectory of observed positions fixes every state and action (velocities and accelerations are
its finite differences, :func:`states_from_positions`) and the trajectory density is the product
of the policy densities. The noise of eq. 3.1 is carried by the stochastic (soft) policy instead.

Goal-augmented state: ``z = [s; g]`` (13) with ``g`` constant, so that one backward pass serves
every goal position at once. Costs: ``c(s, a, g) = x̃ᵀ M x̃`` with ``x̃ = [a; s − s_g]`` (eq. 3.2 with
the position measured from the goal, M 13×13) and the final cost
``(s − s_g)ᵀ M_f (s − s_g) = zᵀ Dᵀ M_f D z`` (eq. 3.3, D = [I₁₀, −E], E puts g in POS).

Why the running cost sees ``s − s_g`` and not ``s`` (eq. 3.2 as printed): with the absolute
position in ``x = [a; s]`` the learnt ``M`` can price where the hand is in the *training room*
(its ``POS``/``ONE`` entries form ``(p − c)ᵀ Q (p − c)`` for a fixed point ``c``), and a goal
objective trained on one ball layout uses that to separate that layout's balls; on a re-hung
layout the same terms pull toward places where no ball hangs. With ``x̃`` every cost, the
dynamics and the distance prior are unchanged when the hand and all goals move together, so the
posterior depends only on where the goals are relative to the hand (tested).

Soft Bellman recursion (maximum causal entropy), for τ = T−1 … 0, with ``y = [a; z]``::

    Q_τ(z, a) = yᵀ H_τ y,     H_τ = M̃ + Wᵀ P_{τ+1} W,    W = [B̃ Ã]
    V_τ(z)    = −log ∫ exp(−Q_τ(z, a)) da = zᵀ P_τ z + v_τ
    P_τ = H_zz − H_za H_aa⁻¹ H_az,    v_τ = v_{τ+1} + ½ log det(2 H_aa) − (n_a/2) log 2π
    π_τ(a | z) = exp(−(Q_τ − V_τ)) = N(a; K_τ z, Σ_τ),  K_τ = −H_aa⁻¹ H_az,  Σ_τ = (2 H_aa)⁻¹

``K_τ z = K_τ[:, :10] s + k_τ(g)`` where the offset ``k_τ(g) = K_τ[:, ONE] + K_τ[:, 10:] g`` is
the thesis's ``k_t``. ``H_aa = M_aa + Bᵀ P_ss B``: it is positive definite at every step when M is
positive definite and M_f positive semi-definite (P_ss stays PSD as a Schur complement of a PSD
matrix, and the log-det constants live in v_τ), which :mod:`mimic.policies.goal_ioc.params`
guarantees by construction; a non-PD H_aa raises :class:`SolverError` with its eigenvalues.

Trajectories of different lengths share one recursion of horizon ``T_max``: the recursion is time
invariant, so a trajectory with ``T`` states uses steps ``τ(t) = T_max − (T−1) + t``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mimic.errors import SolverError

# -- named layouts (eq. 3.13-3.15) ------------------------------------------------------------
STATE_NAMES = ("x", "y", "z", "vx", "vy", "vz", "ax", "ay", "az", "one")
ACTION_NAMES = ("vx", "vy", "vz")
POS = slice(0, 3)  # position (m)
VEL = slice(3, 6)  # velocity (m/s)
ACC = slice(6, 9)  # acceleration (m/s²)
ONE = 9  # the constant 1 (linear and constant cost terms)
N_S = 10  # state dimension
N_A = 3  # action dimension
N_G = 3  # goal coordinates appended to the state
N_Z = N_S + N_G  # goal-augmented state z = [s; g]
N_X = N_A + N_S  # cost features x = [a; s] (eq. 3.2, 3.9)
GOAL = slice(N_S, N_Z)  # the goal part of z


def dynamics(dt: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of eq. 3.1 for the layout above: A (10, 10), B (10, 3); ``dt`` in seconds."""
    if not dt > 0:
        raise SolverError(f"time step dt must be > 0 s, got {dt}")
    A, B = np.zeros((N_S, N_S)), np.zeros((N_S, N_A))
    eye = np.eye(3)
    A[POS, POS] = eye
    A[ACC, VEL] = -eye / dt
    A[ONE, ONE] = 1.0
    B[POS] = dt * eye
    B[VEL] = eye
    B[ACC] = eye / dt
    return A, B


def augmented_dynamics(dt: float) -> np.ndarray:
    """``W = [B̃ Ã]`` (13, 16) mapping ``y = [a; s; g]`` to the next ``z = [s'; g]``."""
    A, B = dynamics(dt)
    W = np.zeros((N_Z, N_A + N_Z))
    W[:N_S, :N_A] = B
    W[:N_S, N_A : N_A + N_S] = A
    W[GOAL, N_A + N_S :] = np.eye(N_G)
    return W


def goal_offset() -> np.ndarray:
    """``D`` (10, 13) with ``D z = s − s_g`` (eq. 3.3, 3.15)."""
    D = np.zeros((N_S, N_Z))
    D[:, :N_S] = np.eye(N_S)
    D[POS, GOAL] = -np.eye(N_G)
    return D


def states_from_positions(pos_m: np.ndarray, dt: float) -> np.ndarray:
    """States (T, 10) of a trajectory of positions (T, 3), starting at rest.

    ``v_t = (p_t − p_{t−1})/dt``, ``acc_t = (v_t − v_{t−1})/dt`` with ``v_0 = acc_0 = 0``, so the
    states satisfy ``s_{t+1} = A s_t + B a_t`` exactly with ``a_t = v_{t+1}``.
    """
    pos_m = np.asarray(pos_m, dtype=float)
    T = len(pos_m)
    s = np.zeros((T, N_S))
    s[:, POS] = pos_m
    s[1:, VEL] = np.diff(pos_m, axis=0) / dt
    s[1:, ACC] = np.diff(s[:, VEL], axis=0) / dt
    s[:, ONE] = 1.0
    return s


def actions_from_states(states: np.ndarray) -> np.ndarray:
    """Actions (T−1, 3): ``a_t = v_{t+1}`` (eq. 3.14)."""
    return np.asarray(states)[1:, VEL]


@dataclass(frozen=True)
class SoftPolicy:
    """The soft-Riccati solution over a horizon of ``T`` steps (arrays indexed by τ)."""

    K: np.ndarray  # (T, 3, 13) gains on z = [s; g]: mean action K_τ z
    Sigma: np.ndarray  # (T, 3, 3) action covariance Σ_τ = (2 H_aa)⁻¹
    P: np.ndarray  # (T+1, 13, 13) value matrices: V_τ(z) = zᵀ P_τ z + v_τ
    v: np.ndarray  # (T+1,) value constants (log-det terms)
    H: np.ndarray  # (T, 16, 16) Q-function matrices H_τ

    @property
    def horizon(self) -> int:
        return len(self.K)

    def offset(self, n_states: int) -> int:
        """τ of the first state of a trajectory with ``n_states`` states."""
        off = self.horizon - (n_states - 1)
        if off < 0:
            raise SolverError(
                f"trajectory of {n_states} states is longer than the horizon {self.horizon} + 1"
            )
        return off


def soft_riccati(
    M_y: np.ndarray, W: np.ndarray, P_T: np.ndarray, T: int, n_a: int, v_T: float = 0.0
) -> SoftPolicy:
    """Generic soft (maximum-causal-entropy) Riccati recursion, ``y = [a; z]``.

    ``M_y`` (n_a+n, n_a+n) running cost on ``y``, ``W`` (n, n_a+n) dynamics ``z' = W y``,
    ``P_T`` (n, n) final value. Raises :class:`SolverError` when some ``H_aa`` is not PD.
    """
    n = W.shape[0]
    K = np.zeros((T, n_a, n))
    Sigma = np.zeros((T, n_a, n_a))
    P = np.zeros((T + 1, n, n))
    v = np.zeros(T + 1)
    H_all = np.zeros((T, n_a + n, n_a + n))
    P[T], v[T] = P_T, v_T
    log2pi = np.log(2 * np.pi)
    for tau in range(T - 1, -1, -1):
        H = M_y + W.T @ P[tau + 1] @ W
        H = 0.5 * (H + H.T)
        H_aa, H_az, H_zz = H[:n_a, :n_a], H[:n_a, n_a:], H[n_a:, n_a:]
        try:
            L = np.linalg.cholesky(H_aa)
        except np.linalg.LinAlgError:
            raise SolverError(
                f"soft Riccati step τ={tau} of {T}: H_aa is not positive definite "
                f"(eigenvalues {np.linalg.eigvalsh(H_aa)}); M must be PD and M_f PSD"
            ) from None
        K[tau] = -np.linalg.solve(H_aa, H_az)
        Sigma[tau] = 0.5 * np.linalg.inv(H_aa)
        Pt = H_zz + H_az.T @ K[tau]
        P[tau] = 0.5 * (Pt + Pt.T)
        logdet_2Haa = n_a * np.log(2.0) + 2.0 * np.log(np.diag(L)).sum()
        v[tau] = v[tau + 1] + 0.5 * logdet_2Haa - 0.5 * n_a * log2pi
        H_all[tau] = H
    return SoftPolicy(K, Sigma, P, v, H_all)


def relative_map() -> np.ndarray:
    """``C`` (13, 16) with ``C y = x̃ = [a; s − s_g]`` for ``y = [a; s; g]``."""
    C = np.zeros((N_X, N_A + N_Z))
    C[:, :N_X] = np.eye(N_X)
    C[N_A + POS.start : N_A + POS.stop, N_X:] = -np.eye(N_G)
    return C


def embed_running_cost(M: np.ndarray) -> np.ndarray:
    """``M̃ = Cᵀ M C`` (16, 16): the cost ``x̃ᵀ M x̃`` on ``y = [a; s; g]``."""
    C = relative_map()
    return C.T @ M @ C


def solve_goal_lqr(M: np.ndarray, M_f: np.ndarray, dt: float, T: int) -> SoftPolicy:
    """The soft policy for every goal at once (goal-augmented state), horizon ``T`` steps."""
    D = goal_offset()
    return soft_riccati(embed_running_cost(M), augmented_dynamics(dt), D.T @ M_f @ D, T, N_A)


def augment(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``z`` (..., G, 13) from states (..., 10) and goals (G, 3)."""
    s = np.broadcast_to(states[..., None, :], (*states.shape[:-1], len(goals), N_S))
    g = np.broadcast_to(goals, (*states.shape[:-1], len(goals), N_G))
    return np.concatenate([s, g], axis=-1)


def relative_features(states: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``x̃_t(g) = [v_{t+1}; s_t − s_g]`` (T−1, G, 13) along one trajectory for every goal."""
    x = np.concatenate([states[1:, VEL], states[:-1]], axis=1)
    xg = np.broadcast_to(x[:, None], (len(x), len(goals), N_X)).copy()
    xg[:, :, N_A + POS.start : N_A + POS.stop] -= goals[None]
    return xg


def running_costs(states: np.ndarray, M: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``c(s_t, a_t, g) = x̃_tᵀ M x̃_t`` (T−1, G) along one trajectory for every goal."""
    x = relative_features(states, goals)
    return ((x @ M) * x).sum(-1)


def prefix_loglik(pol: SoftPolicy, M: np.ndarray, states: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """``log P(s_{0:t} | g)`` (T, G) for every prefix of one trajectory and every goal.

    Telescoping the policy densities (deterministic dynamics)::

        Σ_{t'<t} log π_{τ(t')}(a_t' | z_t') = −Σ_{t'<t} c(s_t', a_t') − V_{τ(t)}(z_t) + V_{τ(0)}(z_0)

    which at ``t = T−1`` includes the final cost (V_{T_max} is the final cost).
    """
    T = len(states)
    off = pol.offset(T)
    z = augment(states, goals)  # (T, G, 13)
    P = pol.P[off : off + T]  # (T, 13, 13)
    V = ((z @ P) * z).sum(-1) + pol.v[off : off + T, None]
    C = np.concatenate([np.zeros((1, len(goals))), np.cumsum(running_costs(states, M, goals), axis=0)])
    return -C - V + V[:1]


def log_distance_prior(pos_m: np.ndarray, goals: np.ndarray, beta: float) -> np.ndarray:
    """``log P(g | s_t) = −β·‖p_t − g‖ − log Σ_g' exp(−β‖p_t − g'‖)`` (eq. 3.17), (T, G)."""
    d = np.linalg.norm(pos_m[:, None, :] - goals[None], axis=-1)
    return _log_normalise(-beta * d)


def goal_posterior(loglik: np.ndarray, log_prior: np.ndarray) -> np.ndarray:
    """``log P(g | s_{0:t})`` (T, G) from eq. 3.4/3.12: likelihood × prior, normalised over goals."""
    return _log_normalise(loglik + log_prior)


def _log_normalise(a: np.ndarray) -> np.ndarray:
    m = a.max(axis=-1, keepdims=True)
    return a - (m + np.log(np.exp(a - m).sum(axis=-1, keepdims=True)))


def sample_trajectory(
    pol: SoftPolicy, s0: np.ndarray, goal: np.ndarray, n_states: int, dt: float, rng: np.random.Generator
) -> np.ndarray:
    """Sample states (n_states, 10) from the soft policy toward ``goal``, ending at τ = T_max."""
    W = augmented_dynamics(dt)
    off = pol.offset(n_states)
    z = np.concatenate([s0, goal])
    out = [s0.copy()]
    for t in range(n_states - 1):
        tau = off + t
        a = rng.multivariate_normal(pol.K[tau] @ z, pol.Sigma[tau])
        z = W @ np.concatenate([a, z])
        out.append(z[:N_S].copy())
    return np.array(out)
