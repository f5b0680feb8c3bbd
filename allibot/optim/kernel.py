"""bayesopt's kernel, ARD Matérn 5/2 times a signal variance, with weak priors on both.

Without priors the maximum-likelihood length-scales degenerate on a handful of points
(some at 10²-10³, the parameter ignored; others at 0.08 of the box), and on 5-D gaits the
GP stays stuck near the baseline. The default priors are BoTorch's: a log-normal length-scale
prior whose median grows with √d (Hvarfner et al. 2024) and a Gamma(2, 0.15) signal
variance; ``KernelPriors`` names the alternatives (docs/optimizer.md, "Surrogate").
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ax.generators.torch.botorch_modular.kernels import ScaleMaternKernel
from gpytorch.priors import GammaPrior, LogNormalPrior

from allibot.config.schema import LengthscalePrior, OptimizerConfig

UNIT_LOG_SCALE = 0.5  # the unit prior's log-normal σ: mode exp(μ - σ²) = 1 with μ = σ²


@dataclass(frozen=True)
class KernelPriors:
    """The kernel's hyper-parameter priors: ``lengthscale`` (``LengthscalePrior``) and the
    rate of the signal variance's Gamma(2, rate) prior (its mode 1/rate on standardized speeds)."""

    lengthscale: LengthscalePrior = OptimizerConfig.lengthscale_prior
    signal_variance_rate: float = OptimizerConfig.signal_variance_rate

    @classmethod
    def of(cls, opt: OptimizerConfig) -> KernelPriors:
        return cls(opt.lengthscale_prior, opt.signal_variance_rate)

    def lengthscale_prior(self, dims: int) -> LogNormalPrior:
        if self.lengthscale == LengthscalePrior.unit:
            return LogNormalPrior(loc=UNIT_LOG_SCALE**2, scale=UNIT_LOG_SCALE)
        return LogNormalPrior(loc=math.sqrt(2) + math.log(dims) / 2, scale=math.sqrt(3))


DEFAULT_PRIORS = KernelPriors()


def kernel_options(dims: int, priors: KernelPriors = DEFAULT_PRIORS) -> dict:
    """The options of Ax's ``ScaleMaternKernel`` for ``dims`` parameters."""
    return {
        "ard_num_dims": dims,
        "lengthscale_prior": priors.lengthscale_prior(dims),
        "outputscale_prior": GammaPrior(2.0, priors.signal_variance_rate),
    }


def matern_kernel(dims: int) -> ScaleMaternKernel:
    """The kernel itself, for the GPs allibot fits outside Ax (a prior's landscape)."""
    return ScaleMaternKernel(**kernel_options(dims))
