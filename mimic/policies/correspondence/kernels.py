"""Linear, kernel-ridge and SVR correspondence baselines: scikit-learn fits, numpy predictions.

Each model is fit with scikit-learn and kept as the arrays that define its prediction:

* linear regression: ``ŷ = W x + b`` (``W`` (7, 14), ``b`` (7,));
* kernel ridge and SVR are kernel expansions over support points ``S`` (m, 14) in standardised
  input space: ``ẑ = K(z(x), S) A + c`` with dual coefficients ``A`` (m, 7) and intercept ``c``
  (kernel ridge: ``c = 0``; SVR: one libsvm intercept per joint), then ``ŷ = ẑ σ_y + μ_y``;
  ``K`` is ``exp(−γ‖z − s‖²)`` (RBF) or ``(γ zᵀs + c₀)^d`` (polynomial). SVR is fit per joint (7
  ``SVR``s on one subsample); ``S`` is the union of their support vectors and each joint's column of
  ``A`` is zero where that point is not one of its support vectors.

:func:`fit_sklearn` checks that the numpy prediction equals scikit-learn's on the training inputs
before a model is returned (two implementations that must agree).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mimic.errors import CheckpointError, SolverError
from mimic.policies.checkpoint import check_tensors
from mimic.policies.correspondence.base import Standardiser, as_batch, dims_of, standardiser_shapes
from mimic.policies.correspondence.config import N_IN, CorrespondenceConfig

KERNELS = {
    "kernel-poly2": ("poly", 2),
    "kernel-rbf": ("rbf", 0),
    "svr-poly2": ("poly", 2),
    "svr-poly3": ("poly", 3),
    "svr-rbf": ("rbf", 0),
}


def kernel_matrix(
    Z: np.ndarray, S: np.ndarray, kind: str, gamma: float, degree: int, coef0: float
) -> np.ndarray:
    """``K (n, m)`` between rows of ``Z`` and ``S`` (same formulas as ``sklearn.metrics.pairwise``)."""
    if kind == "rbf":
        d2 = (Z * Z).sum(1)[:, None] + (S * S).sum(1)[None, :] - 2.0 * Z @ S.T
        return np.exp(-gamma * np.maximum(d2, 0.0))
    return (gamma * Z @ S.T + coef0) ** degree


@dataclass
class LinearModel:
    """``ŷ = W x + b`` (ordinary least squares; the thesis's state-of-the-art baseline)."""

    W: np.ndarray  # (n_out, n_in): (7, 14) in the thesis layout
    b: np.ndarray  # (n_out,)
    name: str = "linear"

    def predict(self, X: np.ndarray) -> np.ndarray:
        Xb, single = as_batch(X, self.W.shape[1])
        Y = Xb @ self.W.T + self.b
        return Y[0] if single else Y

    def tensors(self) -> dict[str, np.ndarray]:
        return {"W": self.W, "b": self.b}

    def params(self) -> dict[str, Any]:
        return {}

    @classmethod
    def from_checkpoint(
        cls, name: str, params: dict[str, Any], t: dict[str, np.ndarray], where: object
    ) -> LinearModel:
        if "W" not in t:
            raise CheckpointError(f"{where}: missing tensor 'W' (the linear map)")
        n_out, n_in = t["W"].shape
        check_tensors(where, t, {"W": (n_out, n_in), "b": (n_out,)})
        return cls(t["W"].astype(np.float64), t["b"].astype(np.float64))


@dataclass
class KernelExpansionModel:
    """``ŷ = unz(K(z(x), S) A + c)`` — kernel ridge or SVR (see module docstring)."""

    name: str
    kind: str  # "rbf" or "poly"
    gamma: float
    degree: int
    coef0: float
    S: np.ndarray  # (m, n_in) support points, standardised inputs
    A: np.ndarray  # (m, n_out) dual coefficients
    c: np.ndarray  # (n_out,) intercepts (standardised targets)
    std: Standardiser
    info: dict[str, Any] = field(default_factory=dict)  # subsample size, support vectors

    def predict(self, X: np.ndarray) -> np.ndarray:
        Xb, single = as_batch(X, self.S.shape[1])
        K = kernel_matrix(self.std.zx(Xb), self.S, self.kind, self.gamma, self.degree, self.coef0)
        Y = self.std.unzy(K @ self.A + self.c)
        return Y[0] if single else Y

    def tensors(self) -> dict[str, np.ndarray]:
        return {"S": self.S, "A": self.A, "c": self.c, **self.std.tensors()}

    def params(self) -> dict[str, Any]:
        return {
            "kernel": self.kind,
            "gamma": self.gamma,
            "degree": self.degree,
            "coef0": self.coef0,
            **self.info,
        }

    @classmethod
    def from_checkpoint(
        cls, name: str, p: dict[str, Any], t: dict[str, np.ndarray], where: object
    ) -> KernelExpansionModel:
        if "S" not in t:
            raise CheckpointError(f"{where}: missing tensor 'S' (support points)")
        m = t["S"].shape[0]
        n_in, n_out = dims_of(t, where)
        shapes = {"S": (m, n_in), "A": (m, n_out), "c": (n_out,), **standardiser_shapes(n_in, n_out)}
        check_tensors(where, t, shapes)
        info = {k: v for k, v in p.items() if k not in ("kernel", "gamma", "degree", "coef0")}
        return cls(
            name,
            p["kernel"],
            float(p["gamma"]),
            int(p["degree"]),
            float(p["coef0"]),
            t["S"].astype(np.float64),
            t["A"].astype(np.float64),
            t["c"].astype(np.float64),
            Standardiser.from_tensors(t),
            info,
        )


def _subsample(n: int, m: int, rng: np.random.Generator) -> np.ndarray:
    return np.sort(rng.choice(n, size=min(n, m), replace=False))


def _fit_kernel_ridge(
    name: str, X: np.ndarray, Y: np.ndarray, cfg: CorrespondenceConfig
) -> tuple[KernelExpansionModel, Any]:
    from sklearn.kernel_ridge import KernelRidge

    kind, degree = KERNELS[name]
    k = cfg.kernel
    gamma = k.gamma * N_IN / X.shape[1]  # the recipe's gamma is for 14 inputs: 1 / n_features
    idx = _subsample(len(X), k.max_train, np.random.default_rng(cfg.seed))
    std = Standardiser.fit(X, Y)
    Z, T = std.zx(X[idx]), std.zy(Y[idx])
    kr = KernelRidge(
        alpha=k.alpha,
        kernel="poly" if kind == "poly" else "rbf",
        gamma=gamma,
        degree=max(degree, 1),
        coef0=k.coef0,
    ).fit(Z, T)
    model = KernelExpansionModel(
        name,
        kind,
        gamma,
        max(degree, 1),
        k.coef0,
        Z,
        np.asarray(kr.dual_coef_),
        np.zeros(Y.shape[1]),
        std,
        {"subsample": len(idx), "support_points": len(idx)},
    )
    return model, (lambda Xq: std.unzy(kr.predict(std.zx(Xq))))


def _fit_svr(
    name: str, X: np.ndarray, Y: np.ndarray, cfg: CorrespondenceConfig
) -> tuple[KernelExpansionModel, Any]:
    from sklearn.svm import SVR

    kind, degree = KERNELS[name]
    s = cfg.svr
    gamma = s.gamma * N_IN / X.shape[1]  # the recipe's gamma is for 14 inputs: 1 / n_features
    idx = _subsample(len(X), s.max_train, np.random.default_rng(cfg.seed))
    std = Standardiser.fit(X, Y)
    Z, T = std.zx(X[idx]), std.zy(Y[idx])
    svrs = [
        SVR(kernel=kind, C=s.C, epsilon=s.epsilon, gamma=gamma, degree=max(degree, 1), coef0=s.coef0).fit(
            Z, T[:, j]
        )
        for j in range(Y.shape[1])
    ]
    union = np.unique(np.concatenate([m.support_ for m in svrs]))
    pos = {int(i): r for r, i in enumerate(union)}
    A = np.zeros((len(union), Y.shape[1]))
    for j, m in enumerate(svrs):
        A[[pos[int(i)] for i in m.support_], j] = m.dual_coef_[0]
    c = np.array([float(m.intercept_[0]) for m in svrs])
    model = KernelExpansionModel(
        name,
        kind,
        gamma,
        max(degree, 1),
        s.coef0,
        Z[union],
        A,
        c,
        std,
        {"subsample": len(idx), "support_points": len(union)},
    )
    return model, (lambda Xq: std.unzy(np.stack([m.predict(std.zx(Xq)) for m in svrs], axis=1)))


def _fit_linear(
    name: str, X: np.ndarray, Y: np.ndarray, cfg: CorrespondenceConfig
) -> tuple[LinearModel, Any]:
    from sklearn.linear_model import LinearRegression

    lr = LinearRegression().fit(X, Y)
    return LinearModel(
        np.asarray(lr.coef_, dtype=np.float64), np.asarray(lr.intercept_, dtype=np.float64)
    ), lr.predict


def fit_sklearn(
    name: str, X: np.ndarray, Y: np.ndarray, cfg: CorrespondenceConfig, check_n: int = 500
) -> Any:
    """Fit model ``name`` on ``X (n, n_in)``, ``Y (n, n_out)``; verify numpy == scikit-learn predictions."""
    fit = _fit_linear if name == "linear" else _fit_svr if name.startswith("svr-") else _fit_kernel_ridge
    model, sk_predict = fit(name, X, Y, cfg)
    Xc = X[:: max(1, len(X) // check_n)]
    ours, theirs = model.predict(Xc), sk_predict(Xc)
    err = float(np.max(np.abs(ours - theirs)))
    if not err <= 1e-6 * (1.0 + float(np.max(np.abs(theirs)))):
        raise SolverError(f"{name}: numpy prediction differs from scikit-learn's by {err:.3g} rad")
    return model
