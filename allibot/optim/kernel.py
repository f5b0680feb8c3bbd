"""bayesopt's kernel, ARD Matérn 5/2 times a signal variance, with BoTorch's weak priors on both.

Without priors the maximum-likelihood length-scales degenerate on a handful of points
(some at 10²-10³, the parameter ignored; others at 0.08 of the box), and on 5-D gaits the
GP stays stuck near the baseline. The priors are BoTorch's: a log-normal length-scale
prior whose median grows with √d (Hvarfner et al. 2024) and a Gamma(2, 0.15) signal
variance (docs/optimizer.md, "Surrogate").
"""

from __future__ import annotations

import math

from ax.generators.torch.botorch_modular.kernels import ScaleMaternKernel
from gpytorch.priors import GammaPrior, LogNormalPrior


def kernel_options(dims: int, priors: bool = True) -> dict:
    """The options of Ax's ``ScaleMaternKernel`` for ``dims`` parameters."""
    options: dict = {"ard_num_dims": dims}
    if priors:
        options["lengthscale_prior"] = LogNormalPrior(loc=math.sqrt(2) + math.log(dims) / 2, scale=math.sqrt(3))
        options["outputscale_prior"] = GammaPrior(2.0, 0.15)
    return options


def matern_kernel(dims: int) -> ScaleMaternKernel:
    """The kernel itself, for the GPs allibot fits outside Ax (a prior's landscape)."""
    return ScaleMaternKernel(**kernel_options(dims))
