"""PILQR hyper-parameters (``policies/pilqr.toml``)."""

from __future__ import annotations

from dataclasses import dataclass, field

from mimic.config import require


@dataclass(frozen=True)
class AlgorithmConfig:
    """The PILQR algorithm itself (Chebotar et al. 2017), independent of the task."""

    iterations: int = 15  # PILQR iterations after the initial samples (thesis: 15)
    samples: int = 10  # rollouts per iteration (thesis: 10 initial random samples)
    base_kl_step: float = 0.2  # ε per time step before step adaptation (KL bound ε = base · mult · T)
    min_step_mult: float = 0.1  # lower clamp of the step multiplier
    max_step_mult: float = 10.0  # upper clamp of the step multiplier
    init_variance: float = 0.01  # initial exploration variance Sigma_0 = var · I (rad² for joint targets)
    gmm_clusters: int = 8  # mixture components of the dynamics prior
    gmm_max_samples: int = 20  # trajectories kept for the prior (most recent)
    prior_strength: float = 1.0  # pseudo-counts m = n0 of the normal-inverse-Wishart prior
    pi2_kl: float = 1.0  # KL bound of the PI² temperature dual per time step
    pi2_min_temperature: float = 1e-3  # lower bound of the PI² temperature η_t
    covariance_damping: float = 2.0  # PI² covariance multiplier exponent 1/d (0: plain weighted ML)
    min_variance: float = 1e-5  # floor of the controller's covariance eigenvalues (rad²; ~0.003 rad std)
    use_pi2: bool = True  # PILQR (True) or LQR-FLM alone (False)
    seed: int = 0  # noise and mixture seed

    def __post_init__(self) -> None:
        require(self.iterations >= 1, f"iterations must be >= 1, got {self.iterations}")
        require(self.samples >= 2, f"samples must be >= 2, got {self.samples}")
        require(self.base_kl_step > 0, f"base_kl_step must be > 0, got {self.base_kl_step}")
        require(0 < self.min_step_mult <= self.max_step_mult, "need 0 < min_step_mult <= max_step_mult")
        require(self.init_variance > 0, f"init_variance must be > 0, got {self.init_variance}")
        require(self.gmm_clusters >= 1, f"gmm_clusters must be >= 1, got {self.gmm_clusters}")
        require(self.gmm_max_samples >= self.samples, "gmm_max_samples must be >= samples")
        require(self.prior_strength >= 0, f"prior_strength must be >= 0, got {self.prior_strength}")
        require(self.pi2_kl > 0, f"pi2_kl must be > 0, got {self.pi2_kl}")
        require(
            self.covariance_damping >= 0, f"covariance_damping must be >= 0, got {self.covariance_damping}"
        )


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

    def __post_init__(self) -> None:
        require(self.alpha >= 0 and self.beta >= 0, "alpha and beta must be >= 0")
        require(self.gamma > 0, f"gamma must be > 0, got {self.gamma}")
        require(self.a1 >= 0 and self.a2 >= 0, "a1 and a2 must be >= 0")
        require(self.action_weight >= 0, f"action_weight must be >= 0, got {self.action_weight}")


@dataclass(frozen=True)
class PilqrConfig:
    """Everything ``mimic train pilqr`` needs besides the paths."""

    algorithm: AlgorithmConfig = field(default_factory=AlgorithmConfig)
    cost: MopCostConfig = field(default_factory=MopCostConfig)
    horizon: int = 40  # control steps per rollout (the human video is resampled to this length)
    control_hz: float = 10.0  # control rate of the rollouts (joint targets per second)
    image_size: int = 64  # first-person render size fed to the TCN (square, pixels)
    workers: int = 1  # torchrl collector worker processes (1: SyncDataCollector)
    log_frames_every: int = 5  # log one rollout's frames every this many iterations

    def __post_init__(self) -> None:
        require(self.horizon >= 2, f"horizon must be >= 2, got {self.horizon}")
        require(self.control_hz > 0, f"control_hz must be > 0, got {self.control_hz}")
        require(16 <= self.image_size <= 299, f"image_size must be in 16..299, got {self.image_size}")
        require(self.workers >= 1, f"workers must be >= 1, got {self.workers}")
        require(self.log_frames_every >= 1, "log_frames_every must be >= 1")
