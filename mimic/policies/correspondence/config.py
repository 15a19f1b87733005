"""Hyper-parameters of the correspondence models (``policies/correspondence-*.toml``).

Chosen once, for stated reasons, and not tuned to any figure of the thesis: inputs and targets are
standardised (z-scores) before every kernel method, so scikit-learn's usual defaults mean the same
thing here as on any standardised problem (RBF/poly ``gamma = 1 / n_features``, SVR ``C = 1``,
``epsilon = 0.1`` standard deviations). Exact kernel methods are O(n²) memory and O(n³) (kernel
ridge) or worse (SVR) time, which does not fit tens of thousands of samples on 2 cores: they are fit
on a uniform random **subsample** of ``max_train`` frames (reported in every table).
"""

from __future__ import annotations

from dataclasses import dataclass, field

from mimic.config import require

MODELS = ("linear", "kernel-poly2", "kernel-rbf", "svr-poly2", "svr-poly3", "svr-rbf", "mlp")
N_IN, N_OUT = 14, 7  # observation.state → action


@dataclass(frozen=True)
class KernelConfig:
    """Kernel ridge regression (``sklearn.kernel_ridge.KernelRidge``) on a subsample."""

    max_train: int = 3000  # subsample size (exact kernel ridge is O(m³))
    alpha: float = 1e-2  # ridge penalty, standardised targets
    gamma: float = 1.0 / 14  # kernel scale on standardised inputs (sklearn's 1 / n_features)
    coef0: float = 1.0  # polynomial kernel offset (sklearn default)

    def __post_init__(self) -> None:
        require(50 <= self.max_train <= 20000, f"kernel max_train must be in 50..20000, got {self.max_train}")
        require(
            self.alpha > 0 and self.gamma > 0,
            f"kernel alpha and gamma must be > 0, got {self.alpha}, {self.gamma}",
        )


@dataclass(frozen=True)
class SVRConfig:
    """ε-SVR (``sklearn.svm.SVR``), one per joint, on a shared subsample."""

    max_train: int = 4000  # subsample size (libsvm is between O(m²) and O(m³))
    C: float = 1.0  # box constraint (sklearn default)
    epsilon: float = 0.1  # insensitive tube, standardised targets (sklearn default)
    gamma: float = 1.0 / 14  # kernel scale on standardised inputs
    coef0: float = 1.0  # polynomial kernel offset (sklearn's 0 makes poly2 blind to linear terms)

    def __post_init__(self) -> None:
        require(50 <= self.max_train <= 20000, f"svr max_train must be in 50..20000, got {self.max_train}")
        require(
            self.C > 0 and self.epsilon >= 0,
            f"svr C must be > 0 and epsilon >= 0, got {self.C}, {self.epsilon}",
        )


@dataclass(frozen=True)
class MLPConfig:
    """The deep correspondence network (thesis §2.3.3, Figure 5) and its training (§2.4.5)."""

    depth: int = 5  # sigmoid hidden layers (thesis: 5)
    width: int = 64  # units per hidden layer (thesis: 64)
    lr: float = 1e-3  # Adam learning rate (Adam's default)
    batch_size: int = 32  # minibatch size (Keras' default, the thesis's 2019 toolkit)
    max_epochs: int = 400  # hard cap if the convergence rule never fires
    tol: float = 1e-4  # convergence: training-loss range over the last `window` epochs < tol
    window: int = 10  # epochs in the convergence window (thesis: ten)
    patience: int = 0  # > 0: also stop when the validation loss has not improved for this many epochs
    val_fraction: float = 0.1  # frames held out (per episode, the tail) to log a validation loss
    search_trials: int = 6  # --search: random (depth, width) candidates tried
    search_epochs: int = 25  # --search: epochs per candidate
    search_max_depth: int = 20  # --search: depth range 1..this (thesis: up to 20)
    search_max_width: int = 256  # --search: widths 16, 32, ... up to this (thesis: multiples of 16)

    def __post_init__(self) -> None:
        require(1 <= self.depth <= 20, f"mlp depth must be in 1..20, got {self.depth}")
        require(self.width >= 1, f"mlp width must be >= 1, got {self.width}")
        require(self.lr > 0 and self.tol > 0, f"mlp lr and tol must be > 0, got {self.lr}, {self.tol}")
        require(self.batch_size >= 1 and self.max_epochs >= 1, "mlp batch_size and max_epochs must be >= 1")
        require(self.patience >= 0, f"mlp patience must be >= 0 (0 = off), got {self.patience}")
        require(
            2 <= self.window <= self.max_epochs, f"mlp window must be in 2..max_epochs, got {self.window}"
        )
        require(
            0.0 <= self.val_fraction < 0.5, f"mlp val_fraction must be in [0, 0.5), got {self.val_fraction}"
        )
        require(
            self.search_trials >= 1 and self.search_epochs >= 1,
            "mlp search_trials/search_epochs must be >= 1",
        )
        require(
            1 <= self.search_max_depth <= 20,
            f"search_max_depth must be in 1..20, got {self.search_max_depth}",
        )
        require(self.search_max_width >= 16, f"search_max_width must be >= 16, got {self.search_max_width}")


@dataclass(frozen=True)
class CorrespondenceConfig:
    """Everything ``mimic train correspondence`` needs besides the data."""

    model: str = "mlp"  # one of MODELS (the rows of Table I)
    arm: str = "right"  # which arm's episodes to train on
    seed: int = 0  # subsampling, initialisation, minibatch order
    # beyond the thesis (both default off, the thesis's protocol):
    calibrated: bool = False  # inputs body-normalised by the session's observation.calibration
    align_lag: bool = False  # train on pairs re-aligned by each session's lag estimated from the data
    kernel: KernelConfig = field(default_factory=KernelConfig)
    svr: SVRConfig = field(default_factory=SVRConfig)
    mlp: MLPConfig = field(default_factory=MLPConfig)

    def __post_init__(self) -> None:
        require(self.model in MODELS, f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        require(self.arm in ("right", "left"), f"arm must be right or left, got {self.arm!r}")
