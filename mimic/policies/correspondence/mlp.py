"""The deep correspondence network (thesis §2.3.3, Figure 5) in torch, and its numpy forward pass.

Architecture, on standardised inputs ``z = (x − μ_x)/σ_x`` (14) and targets (7):

    a₀ = ReLU(W₀ z + b₀)                     input layer, ``width`` units       (eq. 2.3, f = ReLU)
    a_i = σ(W_i a_{i−1} + b_i), i = 1..depth   hidden layers, sigmoid            (eq. 2.3, f = sigmoid)
    ŷ = σ_y (W_o a_depth + b_o) + μ_y          linear output, 7 joint angles (rad)

Loss: MSE (eq. 2.4) on standardised targets; optimiser: Adam (lr 1e-3). Training stops when the
epoch-mean training loss varies by less than ``tol`` (1e-4) over the last ``window`` (10) epochs
(§2.4.5), or at ``max_epochs``. ``--search`` tries random (depth 1..20, width a multiple of 16)
candidates for a few epochs each and keeps the lowest validation loss (§2.4.5).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from mimic.policies.checkpoint import check_tensors
from mimic.policies.correspondence.base import Standardiser, as_batch, dims_of, standardiser_shapes
from mimic.policies.correspondence.config import MLPConfig


def build_torch(depth: int, width: int, n_in: int = 14, n_out: int = 7, activation: str = "sigmoid") -> Any:
    """The torch ``nn.Sequential``: Linear+ReLU, ``depth`` × (Linear+activation), Linear (Glorot init).

    ``activation``: ``sigmoid`` (the thesis) or ``tanh`` (a variant, zero-centred)."""
    from torch import nn

    act = {"sigmoid": nn.Sigmoid, "tanh": nn.Tanh}[activation]
    layers: list[Any] = [nn.Linear(n_in, width), nn.ReLU()]
    for _ in range(depth):
        layers += [nn.Linear(width, width), act()]
    layers.append(nn.Linear(width, n_out))
    net = nn.Sequential(*layers)
    for m in net:  # Keras' defaults (the thesis's 2019 toolkit): Glorot-uniform weights, zero biases
        if isinstance(m, nn.Linear):
            nn.init.xavier_uniform_(m.weight)
            nn.init.zeros_(m.bias)
    return net


def _sigmoid(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))  # = 1 / (1 + e^{−x}), without overflow


@dataclass
class MLPModel:
    """Weights ``W[i] (out, in)``, ``b[i]`` of the ``depth + 2`` linear layers, plus the standardiser."""

    depth: int
    width: int
    W: list[np.ndarray]
    b: list[np.ndarray]
    std: Standardiser
    info: dict[str, Any] = field(default_factory=dict)  # epochs, converged, losses
    name: str = "mlp"

    @property
    def activation(self) -> str:
        return str(self.info.get("activation", "sigmoid"))

    def predict(self, X: np.ndarray) -> np.ndarray:
        """numpy forward pass (float64) of the module docstring's equations."""
        Xb, single = as_batch(X, self.W[0].shape[1])
        a = np.maximum(self.std.zx(Xb) @ self.W[0].T + self.b[0], 0.0)
        f = np.tanh if self.activation == "tanh" else _sigmoid
        for W, b in zip(self.W[1:-1], self.b[1:-1], strict=True):
            a = f(a @ W.T + b)
        Y = self.std.unzy(a @ self.W[-1].T + self.b[-1])
        return Y[0] if single else Y

    def predict_one_fast(self, dtype: Any = np.float64) -> Callable[[np.ndarray], np.ndarray]:
        """A single-sample predictor, two numpy calls per layer (equal to :meth:`predict` in float64;
        ``np.float32`` is ~30 % faster here, to ~1e-6 rad).

        The standardisation is folded into the first and last layers, and each sigmoid is written
        as ``σ(z) = ½ (1 + tanh(z/2))`` with the ½-affine folded into the next layer's weights, so a
        hidden layer is ``h_i = tanh(A_i h_{i−1} + c_i)`` with ``A_i = ¼ W_i``,
        ``c_i = ¼ W_i 1 + ½ b_i`` (the first one, after the ReLU: ``A = ½ W``, ``c = ½ b``). The
        bias rides as a last column of ``A`` against a constant 1 at the end of each preallocated
        activation buffer, so a layer is one ``np.dot`` and one ``np.tanh`` into buffers (no
        allocation); a call is ~2 µs of work and ~1 µs of numpy overhead per layer.
        """
        if self.activation != "sigmoid":
            return self.predict
        W0 = self.W[0] / self.std.x_std[None, :]
        b0 = self.b[0] - W0 @ self.std.x_mean
        Wo = self.W[-1] * self.std.y_std[:, None]
        bo = self.b[-1] * self.std.y_std + self.std.y_mean
        layers = []  # (A with the bias column, output buffer with a trailing 1)
        for k, (W, b) in enumerate(zip(self.W[1:-1], self.b[1:-1], strict=True)):
            A, c = (0.5 * W, 0.5 * b) if k == 0 else (0.25 * W, 0.25 * W.sum(1) + 0.5 * b)
            layers.append((np.hstack([A, c[:, None]]).astype(dtype), np.ones(len(b) + 1, dtype)))
        if layers:
            Ao = np.hstack([0.5 * Wo, (bo + 0.5 * Wo.sum(1))[:, None]])
        else:  # depth 0: ReLU layer straight into the output
            Ao = np.hstack([Wo, bo[:, None]])
        Ao = Ao.astype(dtype)
        A0 = np.hstack([W0, b0[:, None]]).astype(dtype)
        x_aug = np.ones(A0.shape[1], dtype)
        a0 = np.ones(len(b0) + 1, dtype)
        n_in = A0.shape[1] - 1
        dot, tanh, relu = np.dot, np.tanh, np.maximum
        x_in, a0_out = x_aug[:n_in], a0[:-1]  # views made once: slicing costs as much as a ufunc call here
        chain = [(A, buf, buf[:-1]) for A, buf in layers]

        def f(x: np.ndarray) -> np.ndarray:
            x_in[:] = x
            dot(A0, x_aug, out=a0_out)
            relu(a0_out, 0.0, out=a0_out)
            h = a0
            for A, buf, z in chain:
                dot(A, h, out=z)
                tanh(z, out=z)
                h = buf
            return dot(Ao, h)

        return f

    def to_torch(self) -> Any:
        import torch

        n_out, n_in = self.W[-1].shape[0], self.W[0].shape[1]
        net = build_torch(self.depth, self.width, n_in, n_out, self.activation).double()
        linears = [m for m in net if isinstance(m, torch.nn.Linear)]
        with torch.no_grad():
            for lin, W, b in zip(linears, self.W, self.b, strict=True):
                lin.weight.copy_(torch.from_numpy(W))
                lin.bias.copy_(torch.from_numpy(b))
        return net

    def tensors(self) -> dict[str, np.ndarray]:
        t = {f"W{i}": W for i, W in enumerate(self.W)} | {f"b{i}": b for i, b in enumerate(self.b)}
        return t | self.std.tensors()

    def params(self) -> dict[str, Any]:
        return {"depth": self.depth, "width": self.width, **self.info}

    @classmethod
    def from_checkpoint(
        cls, name: str, p: dict[str, Any], t: dict[str, np.ndarray], where: object
    ) -> MLPModel:
        depth, width = int(p["depth"]), int(p["width"])
        n_in, n_out = dims_of(t, where)
        dims = [n_in] + [width] * (depth + 1) + [n_out]
        shapes: dict[str, tuple[int, ...]] = {f"W{i}": (dims[i + 1], dims[i]) for i in range(depth + 2)}
        shapes |= {f"b{i}": (dims[i + 1],) for i in range(depth + 2)} | standardiser_shapes(n_in, n_out)
        check_tensors(where, t, shapes)
        W = [t[f"W{i}"].astype(np.float64) for i in range(depth + 2)]
        b = [t[f"b{i}"].astype(np.float64) for i in range(depth + 2)]
        info = {k: v for k, v in p.items() if k not in ("depth", "width")}
        return cls(depth, width, W, b, Standardiser.from_tensors(t), info)

    @classmethod
    def from_torch(
        cls, net: Any, depth: int, width: int, std: Standardiser, info: dict[str, Any]
    ) -> MLPModel:
        import torch

        linears = [m for m in net if isinstance(m, torch.nn.Linear)]
        W = [m.weight.detach().double().numpy().copy() for m in linears]
        b = [m.bias.detach().double().numpy().copy() for m in linears]
        return cls(depth, width, W, b, std, info)


SMOOTH_STEP = 0.05  # standardised-input step of the smoothness penalty (a twentieth of a population SD)


def converged(losses: list[float], window: int, tol: float) -> bool:
    """§2.4.5: the training loss changed by less than ``tol`` over the last ``window`` epochs."""
    if len(losses) < window:
        return False
    last = losses[-window:]
    return max(last) - min(last) < tol


@dataclass
class FitResult:
    net: Any
    train_loss: list[float]
    val_loss: list[float]
    converged: bool
    best_epoch: int | None = None  # early stopping: the epoch whose weights were kept


def train_net(
    Zx: np.ndarray,
    Zy: np.ndarray,
    val: tuple[np.ndarray, np.ndarray] | None,
    depth: int,
    width: int,
    cfg: MLPConfig,
    seed: int,
    max_epochs: int | None = None,
    on_epoch: Callable[[int, float, float], None] | None = None,
) -> FitResult:
    """Adam on minibatch MSE until :func:`converged` (or ``max_epochs``); standardised arrays in.

    With ``cfg.patience > 0`` and a validation set, training also stops once the validation loss
    has not improved for ``patience`` epochs, and the weights of the best validation epoch are
    returned (early stopping; not the thesis's rule, which only watches the training loss).
    """
    import torch

    torch.manual_seed(seed)
    net = build_torch(depth, width, Zx.shape[1], Zy.shape[1], cfg.activation)
    opt = torch.optim.Adam(net.parameters(), lr=cfg.lr, foreach=True)  # one kernel per step, not per tensor
    X, Y = torch.as_tensor(Zx, dtype=torch.float32), torch.as_tensor(Zy, dtype=torch.float32)
    Xv, Yv = (torch.as_tensor(v, dtype=torch.float32) for v in val) if val is not None else (None, None)
    gen = torch.Generator().manual_seed(seed)
    train_loss: list[float] = []
    val_loss: list[float] = []
    early = cfg.patience > 0 and Xv is not None and max_epochs is None
    best: tuple[float, int, dict[str, Any]] = (float("inf"), -1, {})
    for epoch in range(max_epochs or cfg.max_epochs):
        train_loss.append(_epoch(net, opt, X, Y, cfg, gen))
        if Xv is not None:
            with torch.inference_mode():
                val_loss.append(float(torch.mean((net(Xv) - Yv) ** 2)))
        if on_epoch is not None:
            on_epoch(epoch, train_loss[-1], val_loss[-1] if val_loss else float("nan"))
        if max_epochs is None and converged(train_loss, cfg.window, cfg.tol):
            return FitResult(net, train_loss, val_loss, True)
        if early:
            if val_loss[-1] < best[0]:
                best = (val_loss[-1], epoch, {k: v.clone() for k, v in net.state_dict().items()})
            elif epoch - best[1] >= cfg.patience:
                net.load_state_dict(best[2])
                return FitResult(net, train_loss, val_loss, False, best_epoch=best[1])
    return FitResult(net, train_loss, val_loss, False)


def _epoch(net: Any, opt: Any, X: Any, Y: Any, cfg: MLPConfig, gen: Any) -> float:
    """One epoch of Adam on shuffled minibatches; the epoch-mean loss (with the smoothness penalty
    ``E‖f(z + δ) − f(z)‖² / s²``, δ ~ N(0, s²), a finite-difference Jacobian penalty, when set)."""
    import torch

    perm = torch.randperm(len(X), generator=gen)
    total = 0.0
    for i in range(0, len(X), cfg.batch_size):
        idx = perm[i : i + cfg.batch_size]
        xb = X[idx]
        out = net(xb)
        loss = torch.mean((out - Y[idx]) ** 2)
        if cfg.smoothness > 0:
            d = SMOOTH_STEP * torch.randn(xb.shape, generator=gen)
            loss = loss + cfg.smoothness * torch.mean(torch.sum((net(xb + d) - out) ** 2, 1)) / SMOOTH_STEP**2
        opt.zero_grad()
        loss.backward()
        opt.step()
        total += float(loss.detach()) * len(idx)
    return total / len(X)


def search_architecture(
    Zx: np.ndarray,
    Zy: np.ndarray,
    val: tuple[np.ndarray, np.ndarray],
    cfg: MLPConfig,
    seed: int,
) -> tuple[int, int, list[dict[str, float]]]:
    """Random search over (depth, width) by validation loss after ``search_epochs``; best + all trials."""
    rng = np.random.default_rng(seed)
    cands = [(cfg.depth, cfg.width)]
    while len(cands) < cfg.search_trials:
        c = (
            int(rng.integers(1, cfg.search_max_depth + 1)),
            16 * int(rng.integers(1, cfg.search_max_width // 16 + 1)),
        )
        if c not in cands:
            cands.append(c)
    trials = []
    for depth, width in cands:
        r = train_net(Zx, Zy, val, depth, width, cfg, seed, max_epochs=cfg.search_epochs)
        trials.append({"depth": depth, "width": width, "val_loss": min(r.val_loss)})
    best = min(trials, key=lambda t: t["val_loss"])
    return int(best["depth"]), int(best["width"]), trials


@dataclass
class EnsembleModel:
    """The mean prediction of several :class:`MLPModel` nets trained from different seeds (a variant:
    averaging smooths the flat and steep patches each net has in different places)."""

    members: list[MLPModel]
    name: str = "mlp"

    @property
    def info(self) -> dict[str, Any]:
        return {"ensemble": len(self.members), **self.members[0].info}

    def predict(self, X: np.ndarray) -> np.ndarray:
        return np.mean([m.predict(X) for m in self.members], axis=0)

    def tensors(self) -> dict[str, np.ndarray]:
        return {f"e{k}.{n}": v for k, m in enumerate(self.members) for n, v in m.tensors().items()}

    def params(self) -> dict[str, Any]:
        return {"members": [m.params() for m in self.members]}

    @classmethod
    def from_checkpoint(
        cls, name: str, p: dict[str, Any], t: dict[str, np.ndarray], where: object
    ) -> EnsembleModel:
        members = []
        for k, mp in enumerate(p["members"]):
            sub = {n[len(f"e{k}.") :]: v for n, v in t.items() if n.startswith(f"e{k}.")}
            members.append(MLPModel.from_checkpoint(name, mp, sub, f"{where} (ensemble member {k})"))
        return cls(members)
