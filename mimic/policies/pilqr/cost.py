"""Costs for PILQR: derivatives, the sample-based quadratic approximation ĉ, and the mop cost.

A cost returns :class:`CostDerivatives` for sample arrays X (N, T, dX), U (N, T, dU). The quadratic
approximation (:func:`quadratic_approximation`) averages each sample's second-order Taylor expansion,
``ĉ_t(xu) = 1/N Σ_i [c_i + g_iᵀ(xu − xu_i) + ½(xu − xu_i)ᵀ H_i (xu − xu_i)]``; the residual
``c̃_i,t = c_i,t − ĉ_t(xu_i,t)`` is what LQR-FLM does not model and what PI² optimises.

The mop cost (thesis §4.2.2.2) is, per step, with the robot's first-person TCN embedding ``w_t``, the
human third-person embedding ``v_t`` and the mop-head height ``z_t`` (state layout :class:`MopState`):

* eq. 4.2 (negated reward): ``α‖w_t − v_t‖² + β√(γ + ‖w_t − v_t‖²)``;
* eq. 4.3: ``a1 (b1 + z)²`` if ``z ≥ z_const`` else ``a2 (b2 + z)²`` (a penalty: above the floor and,
  more steeply, below it);
* an optional small action term ``λ‖u_t − q_t‖²`` (joint targets near the joints; not in the thesis,
  off with λ = 0).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

from mimic.errors import ConfigError
from mimic.policies.pilqr.lqr import QuadraticCost


@dataclass(frozen=True)
class CostDerivatives:
    """Per-sample cost and derivatives: l (N,T), lx (N,T,dX), lu (N,T,dU), lxx, luu, lux (N,T,dU,dX)."""

    l: np.ndarray
    lx: np.ndarray
    lu: np.ndarray
    lxx: np.ndarray
    luu: np.ndarray
    lux: np.ndarray


class Cost(Protocol):
    def __call__(self, X: np.ndarray, U: np.ndarray) -> CostDerivatives: ...


def quadratic_approximation(X: np.ndarray, U: np.ndarray, d: CostDerivatives) -> QuadraticCost:
    """The mean of the samples' Taylor expansions as a :class:`QuadraticCost` over xu."""
    XU = np.concatenate([X, U], axis=2)
    g = np.concatenate([d.lx, d.lu], axis=2)
    H = np.block([[d.lxx, np.swapaxes(d.lux, 2, 3)], [d.lux, d.luu]])
    Hxu = np.einsum("ntij,ntj->nti", H, XU)
    Cm = H.mean(axis=0)
    cv = (g - Hxu).mean(axis=0)
    cc = (d.l - np.einsum("nti,nti->nt", g, XU) + 0.5 * np.einsum("nti,nti->nt", XU, Hxu)).mean(axis=0)
    return QuadraticCost(0.5 * (Cm + np.swapaxes(Cm, 1, 2)), cv, cc)


def evaluate_quadratic(cost: QuadraticCost, X: np.ndarray, U: np.ndarray) -> np.ndarray:
    """``ĉ_t(xu_i,t)`` for every sample, (N, T)."""
    XU = np.concatenate([X, U], axis=2)
    return (
        0.5 * np.einsum("nti,tij,ntj->nt", XU, cost.Cm, XU) + np.einsum("ti,nti->nt", cost.cv, XU) + cost.cc
    )


@dataclass(frozen=True)
class StateActionQuadratic:
    """``c_t = (x − x*)ᵀ Q (x − x*) + uᵀ R u`` (time-invariant); the linear-quadratic test problem's cost."""

    Q: np.ndarray
    R: np.ndarray
    x_target: np.ndarray | None = None

    def __call__(self, X: np.ndarray, U: np.ndarray) -> CostDerivatives:
        N, T, dX = X.shape
        dU = U.shape[2]
        e = X - (0.0 if self.x_target is None else self.x_target)
        l = np.einsum("nti,ij,ntj->nt", e, self.Q, e) + np.einsum("nti,ij,ntj->nt", U, self.R, U)
        lx, lu = 2 * e @ self.Q, 2 * U @ self.R
        lxx = np.broadcast_to(2 * self.Q, (N, T, dX, dX)).copy()
        luu = np.broadcast_to(2 * self.R, (N, T, dU, dU)).copy()
        return CostDerivatives(l, lx, lu, lxx, luu, np.zeros((N, T, dU, dX)))


@dataclass(frozen=True)
class MopState:
    """The PILQR state layout ``x = [q (n_joints), qd (n_joints), w (embed_dim), z (1)]``."""

    n_joints: int = 6
    embed_dim: int = 32

    @property
    def q(self) -> slice:
        return slice(0, self.n_joints)

    @property
    def qd(self) -> slice:
        return slice(self.n_joints, 2 * self.n_joints)

    @property
    def w(self) -> slice:
        return slice(2 * self.n_joints, 2 * self.n_joints + self.embed_dim)

    @property
    def z(self) -> int:
        return 2 * self.n_joints + self.embed_dim

    @property
    def dim(self) -> int:
        return 2 * self.n_joints + self.embed_dim + 1

    def names(self) -> list[str]:
        return (
            [f"q{i}" for i in range(self.n_joints)]
            + [f"qd{i}" for i in range(self.n_joints)]
            + [f"w{i}" for i in range(self.embed_dim)]
            + ["mop_z"]
        )


@dataclass(frozen=True)
class MopCost:
    """Thesis eqs. 4.2 + 4.3 (+ λ‖u − q‖²) against the human embeddings ``v`` (T, embed_dim)."""

    v: np.ndarray
    layout: MopState
    alpha: float
    beta: float
    gamma: float
    a1: float
    b1: float
    a2: float
    b2: float
    z_const: float
    action_weight: float = 0.0
    burn_in_steps: int = 0  # the first steps carry no state cost (eqs. 4.2, 4.3): the arm settling in

    def mask(self, T: int) -> np.ndarray:
        """(T,) 0 for the burn-in steps, 1 after."""
        return (np.arange(T) >= self.burn_in_steps).astype(float)

    def __post_init__(self) -> None:
        if self.v.ndim != 2 or self.v.shape[1] != self.layout.embed_dim:
            raise ConfigError(
                f"MopCost: human embeddings must be (T, {self.layout.embed_dim}), got {self.v.shape}"
            )

    def terms(self, X: np.ndarray) -> dict[str, np.ndarray]:
        """The two thesis terms separately, (N, T) each: ``tcn`` (eq. 4.2) and ``height`` (eq. 4.3)."""
        d = X[..., self.layout.w] - self.v[: X.shape[1]]
        r2 = np.sum(d * d, axis=-1)
        z = X[..., self.layout.z]
        above = z >= self.z_const
        height = np.where(above, self.a1 * (self.b1 + z) ** 2, self.a2 * (self.b2 + z) ** 2)
        m = self.mask(X.shape[1])
        return {"tcn": m * (self.alpha * r2 + self.beta * np.sqrt(self.gamma + r2)), "height": m * height}

    def __call__(self, X: np.ndarray, U: np.ndarray) -> CostDerivatives:
        N, T, dX = X.shape
        dU = U.shape[2]
        lay = self.layout
        terms = self.terms(X)
        d = X[..., lay.w] - self.v[:T]
        s = np.sqrt(self.gamma + np.sum(d * d, axis=-1))[..., None]  # (N, T, 1)
        lx, lxx = np.zeros((N, T, dX)), np.zeros((N, T, dX, dX))
        lx[..., lay.w] = 2 * self.alpha * d + self.beta * d / s
        eye = np.eye(lay.embed_dim)
        lxx[..., lay.w, lay.w] = (2 * self.alpha + self.beta / s[..., None]) * eye - self.beta * np.einsum(
            "nti,ntj->ntij", d, d
        ) / s[..., None] ** 3
        z = X[..., lay.z]
        a, b = np.where(z >= self.z_const, self.a1, self.a2), np.where(z >= self.z_const, self.b1, self.b2)
        lx[..., lay.z] = 2 * a * (b + z)
        lxx[..., lay.z, lay.z] = 2 * a
        m = self.mask(T)
        lx, lxx = lx * m[None, :, None], lxx * m[None, :, None, None]
        e = U - X[..., lay.q]
        lam = self.action_weight
        l = terms["tcn"] + terms["height"] + lam * np.sum(e * e, axis=-1)
        lu = 2 * lam * e
        lx[..., lay.q] += -2 * lam * e
        lxx[..., lay.q, lay.q] += 2 * lam * np.eye(lay.n_joints)
        luu = np.broadcast_to(2 * lam * np.eye(dU), (N, T, dU, dU)).copy()
        lux = np.zeros((N, T, dU, dX))
        lux[..., lay.q] = -2 * lam * np.eye(dU)
        return CostDerivatives(l, lx, lu, lxx, luu, lux)
