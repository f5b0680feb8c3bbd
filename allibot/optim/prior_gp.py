"""The GP that starts where earlier runs left off: bayesopt's GP with the prior's landscape as its mean.

    f_robot(x) ~ GP(c + w · s(x), k(x, x'))

``s`` is the posterior mean of a GP fitted once on the prior's points (``optimizer.prior``:
simulated, calibrated-simulated or earlier robot runs), z-scored over those points. The
robot's own points fit ``c``, the weight ``w`` and the kernel ``k`` (ARD Matérn 5/2, as
without a prior) by marginal likelihood at every GP trial, so the residual between the
robot and the prior is a GP of its own (the "sim + error" model of Marco et al. 2017,
with the simulator's part known). ``w`` has a Normal(1, 1) prior: with a single robot
point the prior's shape is trusted as it is; when the robot's points contradict it,
``w`` falls towards 0. ``strategy.gp_node`` also offers Ax the cold start's GP and keeps
whichever predicts the robot's points better (leave-one-out).
The multi-task GP beside it (``optimizer.transfer=mtgp``): ``allibot.optim.task_gp`` and docs/transfer.md.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import lru_cache

import torch
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.model import Model
from botorch.models.transforms import Standardize
from botorch.utils.datasets import SupervisedDataset
from botorch.utils.types import DEFAULT
from gpytorch.means import Mean
from gpytorch.mlls import ExactMarginalLogLikelihood
from gpytorch.priors import NormalPrior

from allibot.optim.kernel import matern_kernel

WEIGHT_PRIOR = (1.0, 1.0)  # Normal(mean, std) of w: trusted as it is until the robot's data say otherwise


class Landscape:
    """The prior's speed landscape on the unit cube of the search space, z-scored over its points."""

    def __init__(self, unit_x: torch.Tensor, y: torch.Tensor) -> None:
        kernel = matern_kernel(unit_x.shape[-1])
        self.gp = SingleTaskGP(unit_x, y, covar_module=kernel, outcome_transform=Standardize(1))
        fit_gpytorch_mll(ExactMarginalLogLikelihood(self.gp.likelihood, self.gp))
        self.gp.eval()
        with torch.no_grad():
            at_points = self.raw(unit_x)
        self.centre, self.spread = float(at_points.mean()), float(at_points.std().clamp_min(1e-9))

    def raw(self, unit_x: torch.Tensor) -> torch.Tensor:
        return self.gp.posterior(unit_x).mean.squeeze(-1)

    def __call__(self, unit_x: torch.Tensor) -> torch.Tensor:
        """s(x): differentiable in x, so the acquisition's gradient sees it."""
        return (self.raw(unit_x) - self.centre) / self.spread


@lru_cache(maxsize=8)
def landscape(x: tuple, y: tuple, bounds: tuple) -> Landscape:
    """Fitted once per process and prior: Ax rebuilds the robot's GP before every trial."""
    low, high = (torch.tensor(b, dtype=torch.double) for b in bounds)
    unit_x = (torch.tensor(x, dtype=torch.double) - low) / (high - low)
    return Landscape(unit_x, torch.tensor(y, dtype=torch.double).unsqueeze(-1))


class PriorMean(Mean):
    """c + w · s(x), on the GP's normalized inputs and standardized outputs."""

    def __init__(self, prior: Landscape) -> None:
        super().__init__()
        self.prior = (prior,)  # in a tuple: not a submodule, so fitting the robot's GP leaves it as it is
        self.register_parameter("constant", torch.nn.Parameter(torch.zeros(1, dtype=torch.double)))
        self.register_parameter("weight", torch.nn.Parameter(torch.ones(1, dtype=torch.double)))
        self.register_prior("weight_prior", NormalPrior(*WEIGHT_PRIOR), "weight")

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.constant + self.weight * self.prior[0](x)


class PriorGP(SingleTaskGP):
    """``SingleTaskGP`` with ``PriorMean``; Ax builds it from its options ``prior_x``, ``prior_y``
    (the prior's points, parameters in the search space's units) and ``bounds`` ([low, high] rows)."""

    def __init__(
        self,
        train_X: torch.Tensor,
        train_Y: torch.Tensor,
        train_Yvar: torch.Tensor | None = None,
        likelihood=None,
        covar_module=None,
        outcome_transform=DEFAULT,
        input_transform=None,
        prior_x: Sequence[Sequence[float]] = (),
        prior_y: Sequence[float] = (),
        bounds: Sequence[Sequence[float]] = (),
    ) -> None:
        prior = landscape(tuple(map(tuple, prior_x)), tuple(prior_y), tuple(map(tuple, bounds)))
        super().__init__(
            train_X,
            train_Y,
            train_Yvar,
            likelihood=likelihood,
            covar_module=covar_module,
            mean_module=PriorMean(prior),
            outcome_transform=outcome_transform,
            input_transform=input_transform,
        )

    @classmethod
    def construct_inputs(cls, training_data: SupervisedDataset, **options) -> dict:
        return {**super().construct_inputs(training_data), **options}


def landscape_weight(model: Model) -> float | None:
    """The fitted w of a ``PriorGP`` (None for any other model)."""
    mean = getattr(model, "mean_module", None)
    return float(mean.weight.detach()) if isinstance(mean, PriorMean) else None
