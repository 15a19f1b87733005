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

LEARNED = ("linear", "kernel-poly2", "kernel-rbf", "svr-poly2", "svr-poly3", "svr-rbf", "mlp")
IK_BASELINES = ("ik-calibrated", "ik-average")  # no-oracle IK on a body from the Vive alone (nothing learned)
MODELS = LEARNED + IK_BASELINES
N_IN, N_OUT = 14, 7  # observation.state → action
INPUTS = ("per-arm", "both")  # the arm's own controller / both controllers (the thesis's layout)
TARGETS = ("task", "joint")  # Baxter hand pose then IK / the arm's joint angles (the thesis's target)
POSTURES = ("comfortable", "learned", "none")  # the IK's posture rule of a task-space model


@dataclass(frozen=True)
class KernelConfig:
    """Kernel ridge regression (``sklearn.kernel_ridge.KernelRidge``) on a subsample."""

    max_train: int = 3000  # subsample size (exact kernel ridge is O(m³))
    alpha: float = 1e-2  # ridge penalty, standardised targets
    gamma: float = 1.0 / 14  # kernel scale on standardised inputs (sklearn's 1 / n_features), stated
    # for the 14 inputs of both controllers; a layout with n inputs uses gamma * 14 / n (= 1 / n)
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
    gamma: float = 1.0 / 14  # kernel scale on standardised inputs, for 14 inputs (n inputs: gamma * 14 / n)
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
    # beyond the thesis (well-conditioned variants; the thesis's net is sigmoid, no penalty, one net):
    activation: str = "sigmoid"  # hidden-layer activation: "sigmoid" (thesis) or "tanh"
    smoothness: float = 0.0  # weight of the finite-difference Jacobian penalty (0 = off)
    ensemble: int = 1  # nets averaged (different seeds); 1 = a single net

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
        require(
            self.activation in ("sigmoid", "tanh"),
            f"mlp activation must be sigmoid or tanh, got {self.activation!r}",
        )
        require(self.smoothness >= 0, f"mlp smoothness must be >= 0, got {self.smoothness}")
        require(1 <= self.ensemble <= 10, f"mlp ensemble must be in 1..10, got {self.ensemble}")


@dataclass(frozen=True)
class SelectConfig:
    """The rule that chooses the MLP variant (``[select]``; :mod:`mimic.eval.correspondence_select`):
    leave-one-demonstrator-out over the training demonstrators only, the lowest hand error among the
    candidates whose median smallest singular value of ∂hand target/∂hand is >= ``sigma_floor`` and
    whose share of points with a non-positive real eigenvalue is <= ``max_nonpositive``."""

    candidates: tuple[str, ...] = ("5x64-sigmoid",)  # DEPTHxWIDTH-ACTIVATION[-sSMOOTHNESS][-eENSEMBLE]
    sigma_floor: float = 0.2  # m of hand target per m of hand
    max_nonpositive: float = 0.1  # share of points
    points: int = 40  # hand-range points per withheld training demonstrator

    def __post_init__(self) -> None:
        require(len(self.candidates) >= 1, "select candidates must list at least one network")
        require(self.sigma_floor >= 0, f"select sigma_floor must be >= 0, got {self.sigma_floor}")
        require(
            0 <= self.max_nonpositive <= 1,
            f"select max_nonpositive must be in [0, 1], got {self.max_nonpositive}",
        )
        require(1 <= self.points <= 1000, f"select points must be in 1..1000, got {self.points}")


@dataclass(frozen=True)
class CorrespondenceConfig:
    """Everything ``mimic train correspondence`` needs besides the data."""

    model: str = "mlp"  # one of MODELS (the rows of Table I)
    arm: str = "right"  # which arm's episodes to train on
    seed: int = 0  # subsampling, initialisation, minibatch order
    # beyond the thesis (the defaults are what a person can drive in the teleop loop):
    inputs: str = "per-arm"  # the arm's own controller (default) or "both" controllers (the thesis)
    target: str = (
        "task"  # "task": Vive pose -> Baxter hand pose, joints by IK; "joint": joint angles (thesis)
    )
    posture: str = "comfortable"  # task target: IK posture rule, "comfortable" (the trainer's habit) or
    # "learned" (a joint-space model of the same family predicts the posture prior: the hybrid)
    # beyond the thesis (both default off, the thesis's protocol):
    calibrated: bool = False  # inputs body-normalised by the session's observation.calibration
    align_lag: bool = False  # train on pairs re-aligned by each session's lag estimated from the data
    kernel: KernelConfig = field(default_factory=KernelConfig)
    svr: SVRConfig = field(default_factory=SVRConfig)
    mlp: MLPConfig = field(default_factory=MLPConfig)
    select: SelectConfig = field(default_factory=SelectConfig)

    def __post_init__(self) -> None:
        require(self.model in MODELS, f"model must be one of {', '.join(MODELS)}, got {self.model!r}")
        require(self.arm in ("right", "left"), f"arm must be right or left, got {self.arm!r}")
        require(self.inputs in INPUTS, f"inputs must be one of {', '.join(INPUTS)}, got {self.inputs!r}")
        require(self.target in TARGETS, f"target must be one of {', '.join(TARGETS)}, got {self.target!r}")
        require(
            self.posture in POSTURES, f"posture must be one of {', '.join(POSTURES)}, got {self.posture!r}"
        )
        require(
            not (self.target == "task" and self.posture == "none"),
            "target = 'task' needs an IK posture rule (posture = 'comfortable' or 'learned'), got posture = 'none'",
        )
        require(
            self.model not in IK_BASELINES or (self.target == "task" and self.posture == "comfortable"),
            f"model {self.model!r} is IK on an estimated body: it needs target = 'task' and posture = "
            f"'comfortable', got target = {self.target!r}, posture = {self.posture!r}",
        )
        require(
            self.model != "ik-calibrated" or self.calibrated,
            "model 'ik-calibrated' reads the operator's calibration: it needs calibrated = true",
        )

    @property
    def label(self) -> str:
        """The row name of this variant: the family for the default (per-arm, task, comfortable),
        suffixed otherwise (``-joint``, ``-hybrid``, ``-2c`` for both controllers, ``-cal``, ``-lag``)."""
        if self.model in IK_BASELINES:
            return self.model
        tail = {("task", "comfortable"): "", ("task", "learned"): "-hybrid"}.get(
            (self.target, self.posture), "-joint"
        )
        return (
            self.model
            + ("-2c" if self.inputs == "both" else "")
            + tail
            + ("-cal" if self.calibrated else "")
            + ("-lag" if self.align_lag else "")
        )
