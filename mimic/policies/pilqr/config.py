"""PILQR hyper-parameters (``policies/pilqr.toml``)."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from mimic.config import require

KL_CONSTRAINTS = ("per_step", "trajectory")
TORCHRL_BACKENDS = ("process", "ray")  # through a torchrl collector (mimic.policies.pilqr.envs)
BACKENDS = (
    *TORCHRL_BACKENDS,
    "lockstep",
)  # lockstep: the mop's batched rollouts (mimic.policies.pilqr.lockstep)
STEP_RULES = ("residual", "improvement", "constant")


@dataclass(frozen=True)
class AlgorithmConfig:
    """The PILQR algorithm itself (Chebotar et al. 2017), independent of the task.

    Modes: ``use_lqr`` and ``use_pi2`` both true is PILQR; ``use_pi2 = false`` is LQR-FLM alone
    (model-based); ``use_lqr = false`` is PI² alone (model-free, on the total cost).
    """

    iterations: int = 15  # PILQR iterations after the initial samples (thesis: 15)
    samples: int = 10  # rollouts per iteration (thesis: 10 initial random samples)
    base_kl_step: float = 0.2  # ε per time step before step adaptation (nats; ε_t = base · mult_t)
    kl_constraint: str = "per_step"  # one KL bound and dual η_t per step (reference default) or "trajectory"
    step_rule: str = "residual"  # residual fraction (PILQR paper), "improvement" (LQR-FLM's) or "constant"
    residual_dec: float = (
        0.2  # residual rule: halve ε_t where |c̃| is more than this share of |c| (cost-to-go)
    )
    residual_inc: float = 0.05  # residual rule: double ε_t where it is less than this share
    min_step_mult: float = 0.1  # lower clamp of the step multiplier
    max_step_mult: float = 10.0  # upper clamp of the step multiplier
    init_variance: float = 1.0  # initial exploration Sigma_0 = var · I (action units²; GPS's init_var)
    exploration_snr: float = 0.0  # > 0: floor Σ_t at snr · tr(Σ_dyn,t)/tr(B̂ B̂ᵀ) (≤ init_variance); 0: off
    gmm_clusters: int = 8  # mixture components of the dynamics prior
    gmm_max_samples: int = 100  # trajectories kept for the prior (most recent; GPS: 20), 10 iterations of 10
    prior_strength: float = 10.0  # pseudo-counts m = n0 of the NIW prior: one iteration's samples (GPS: 1)
    pi2_kl: float = 1.0  # KL bound of the PI² temperature dual per time step (nats)
    pi2_min_temperature: float = 1e-3  # lower bound of the PI² temperature η_t
    covariance_damping: float = 2.0  # PI² covariance multiplier exponent 1/d (0: plain weighted ML)
    min_variance: float = 1e-5  # floor of the controller's covariance eigenvalues (action units²)
    pi2_centered: bool = True  # PI² mean update on noise minus its sample mean (False: the reference's)
    use_lqr: bool = True  # the model-based LQR-FLM step (False: PI² alone)
    use_pi2: bool = True  # the model-free PI² step on the residual (False: LQR-FLM alone)
    keep_best: bool = True  # a step that measures worse than the best controller seen is undone (ours)
    bound_pi2: bool = True  # keep the returned (post-PI²) controller within LQR-FLM's KL bound (ours)
    seed: int = 0  # noise and mixture seed

    def __post_init__(self) -> None:
        problems = [
            msg
            for ok, msg in (
                (self.iterations >= 1, f"iterations must be >= 1, got {self.iterations}"),
                (self.samples >= 2, f"samples must be >= 2, got {self.samples}"),
                (self.base_kl_step > 0, f"base_kl_step must be > 0 (a KL bound in nats per step), got {self.base_kl_step}"),
                (self.kl_constraint in KL_CONSTRAINTS, f"kl_constraint must be one of {KL_CONSTRAINTS}, got {self.kl_constraint!r}"),
                (self.step_rule in STEP_RULES, f"step_rule must be one of {STEP_RULES}, got {self.step_rule!r}"),
                (0 <= self.residual_inc <= self.residual_dec, f"need 0 <= residual_inc <= residual_dec, got {self.residual_inc}, {self.residual_dec}"),
                (0 < self.min_step_mult <= self.max_step_mult, f"need 0 < min_step_mult <= max_step_mult, got {self.min_step_mult}, {self.max_step_mult}"),
                (self.init_variance > 0, f"init_variance must be > 0, got {self.init_variance}"),
                (self.gmm_clusters >= 1, f"gmm_clusters must be >= 1, got {self.gmm_clusters}"),
                (self.gmm_max_samples >= self.samples, f"gmm_max_samples must be >= samples, got {self.gmm_max_samples} < {self.samples}"),
                (self.prior_strength >= 0, f"prior_strength must be >= 0, got {self.prior_strength}"),
                (self.pi2_kl > 0, f"pi2_kl must be > 0 (nats), got {self.pi2_kl}"),
                (self.covariance_damping >= 0, f"covariance_damping must be >= 0, got {self.covariance_damping}"),
                (self.min_variance >= 0, f"min_variance must be >= 0, got {self.min_variance}"),
                (self.exploration_snr >= 0, f"exploration_snr must be >= 0, got {self.exploration_snr}"),
                (self.use_lqr or self.use_pi2, "use_lqr and use_pi2 are both false: nothing would update the controller"),
            )
            if not ok
        ]  # fmt: skip
        require(not problems, "; ".join(problems))


@dataclass(frozen=True)
class MopCostConfig:
    """Thesis eqs. 4.2 and 4.3 (weights chosen empirically in the thesis; values here are ours)."""

    alpha: float = 1.0  # α, squared-Euclidean weight of eq. 4.2
    beta: float = 1.0  # β, Huber-style (√(γ + d²)) weight of eq. 4.2
    gamma: float = 1e-3  # γ, small constant of eq. 4.2
    a1: float = 1000.0  # eq. 4.3 weight above the floor (z ≥ z_const), per m² (200 left the mop in the air)
    a2: float = 10000.0  # eq. 4.3 weight below the floor level, per m²
    z_offset: float = 0.0  # b = −(z_const + z_offset); 0 puts both parabolas' minimum at z_const
    action_weight: float = 0.01  # λ of λ‖u − q‖² (not in the thesis; keeps targets near the joints)
    burn_in_steps: int = 0  # the first steps carry no TCN/height cost (0: every step)

    def __post_init__(self) -> None:
        problems = [f"cost.{k} must be a finite number, got {v}" for k, v in dataclasses.asdict(self).items()
                    if not math.isfinite(v)]  # fmt: skip
        if self.burn_in_steps < 0:
            problems.append(f"cost.burn_in_steps must be >= 0, got {self.burn_in_steps}")
        problems += [
            f"cost.{k} must be >= 0 (a weight), got {getattr(self, k)}"
            for k in ("alpha", "beta", "a1", "a2", "action_weight")
            if getattr(self, k) < 0
        ]
        if self.gamma <= 0:
            problems.append(f"cost.gamma must be > 0, got {self.gamma}")
        if self.alpha == 0 and self.beta == 0:
            problems.append("cost.alpha and cost.beta are both 0: the cost would not see the TCN")
        require(not problems, "; ".join(problems))


@dataclass(frozen=True)
class SelectConfig:
    """The grid of ``mimic train pilqr --select-weights`` (criterion: mimic.policies.pilqr.weights)."""

    alpha: list[float] = field(default_factory=lambda: [1.0])
    beta: list[float] = field(default_factory=lambda: [0.0, 1.0])
    gamma: list[float] = field(default_factory=lambda: [1e-3])
    a1: list[float] = field(default_factory=lambda: [0.0, 10.0, 100.0, 1000.0])
    a2: list[float] = field(default_factory=lambda: [1000.0, 10000.0])
    z_offset: list[float] = field(default_factory=lambda: [0.0, 0.01])
    burn_in_steps: list[int] = field(default_factory=lambda: [0, 5, 10])

    def __post_init__(self) -> None:
        problems = []
        for k, xs in dataclasses.asdict(self).items():
            if not xs:
                problems.append(f"select.{k} must list at least one value")
            problems += [f"select.{k} must hold finite numbers >= 0, got {x}" for x in xs
                         if not math.isfinite(x) or x < 0]  # fmt: skip
        problems += [f"select.gamma must be > 0, got {g}" for g in self.gamma if g == 0]
        require(not problems, "; ".join(problems))


@dataclass(frozen=True)
class PilqrConfig:
    """Everything ``mimic train pilqr`` needs besides the paths."""

    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    cost: MopCostConfig = field(default_factory=MopCostConfig)
    select: SelectConfig = field(default_factory=SelectConfig)
    horizon: int = 40  # control steps per rollout (the human video is resampled to this length)
    control_hz: float = 10.0  # control rate of the rollouts (joint targets per second)
    image_size: int = 64  # first-person render size fed to the TCN (square, pixels)
    workers: int = 1  # rollout workers (1 with "process" or "lockstep": in this process)
    # "process" (torchrl MultiSyncCollector), "ray" (torchrl RayCollector) or "lockstep" (a batch's rollouts
    # stepped together, one renderer and one TCN call per step; workers - 1 extra processes)
    backend: str = "process"
    ray_address: str = "local"  # "local": start a Ray instance with `workers` CPUs; else a cluster address
    log_frames_every: int = 5  # log one rollout's frames every this many iterations

    def __post_init__(self) -> None:
        require(self.horizon >= 2, f"horizon must be >= 2, got {self.horizon}")
        require(self.control_hz > 0, f"control_hz must be > 0, got {self.control_hz}")
        require(16 <= self.image_size <= 299, f"image_size must be in 16..299, got {self.image_size}")
        require(self.workers >= 1, f"workers must be >= 1, got {self.workers}")
        require(self.backend in BACKENDS, f"backend must be one of {BACKENDS}, got {self.backend!r}")
        require(
            self.algorithm.samples % self.workers == 0,
            f"algorithm.samples ({self.algorithm.samples}) must be a multiple of workers ({self.workers})",
        )
        require(self.log_frames_every >= 1, "log_frames_every must be >= 1")
