"""Expected-improvement-plus, MATLAB bayesopt's default acquisition, on BoTorch / Ax.

As MathWorks documents it ("Acquisition Function Types", after Bull 2011): choose x by
maximizing expected improvement. If the posterior standard deviation there is below
``exploration_ratio`` × the noise standard deviation (σ_Q(x) < t_σ·σ), x over-exploits;
the kernel is then modified to raise the posterior variance between observations and x
is chosen again: the first time the kernel's signal variance is multiplied by the
number of observations, then by a further 10 each time, up to five times. The last
point is accepted either way.

The GP is bayesopt's: ARD Matérn 5/2 times a signal variance (a ``ScaleKernel``), so the
"kernel parameter" scaled is that signal variance. With K_D = true (noise-free
observations) σ is tiny and only a point already sampled can count as over-exploited.

Expected-improvement-per-second-plus (``per_second``) divides EI by the predicted cost
of evaluating x, μ_S(x): a second GP on the log of each measured trial's wall time (as
Snoek et al. 2012 model it, so the cost stays positive), μ_S = exp(its posterior mean).
The plus rule is the same. On a robot a slow gait costs minutes, on a simulator a gait
that never reaches the goal runs to the timeout.
"""

from __future__ import annotations

import copy
import logging
from typing import Any

import torch
from ax.generators.torch.botorch_modular.acquisition import Acquisition
from ax.storage.botorch_modular_registry import register_acquisition
from botorch.acquisition import AcquisitionFunction
from botorch.fit import fit_gpytorch_mll
from botorch.models import SingleTaskGP
from botorch.models.model import Model
from botorch.models.transforms import Normalize, Standardize
from gpytorch.mlls import ExactMarginalLogLikelihood

from allibot.optim.ax_private import acquisition_model, acquisition_on

logger = logging.getLogger(__name__)

MAX_RETRIES = 5
RETRY_FACTOR = 10.0


def inflation_factors(n_observed: int) -> list[float]:
    """MATLAB's schedule: the signal variance times N (observations), then 10 N, 100 N, ...: five at most."""
    return [float(n_observed) * RETRY_FACTOR**k for k in range(MAX_RETRIES)]


def best_posterior_mean(model: Model, x_observed: torch.Tensor) -> float:
    """MATLAB's EI incumbent: the best posterior mean over the sampled points (speed is maximized)."""
    with torch.no_grad():
        return float(model.posterior(x_observed).mean.max())


def at_fixed_features(
    x_observed: torch.Tensor | None, fixed_features: dict[int, float] | None
) -> torch.Tensor | None:
    """The sampled points with the fixed features (a context: the trial's slope) set to their values.

    With ``optimizer.context=slope`` the incumbent is the best the model predicts *at this trial's
    slope* among the sampled gaits: improving on the fastest point of another slope would compare
    a climb with a descent. Without fixed features, the sampled points as they are."""
    if not fixed_features or x_observed is None:
        return x_observed
    moved = x_observed.clone()
    for column, value in fixed_features.items():
        moved[..., column] = value
    return moved


def best_observed_at(x: torch.Tensor, y: torch.Tensor, fixed_features: dict[int, float]) -> float | None:
    """The best observed value among the sampled points ``x`` (values ``y``) whose fixed features (a
    context: the trial's slope) have the trial's values; None if none was sampled there."""
    here = torch.ones(x.shape[0], dtype=torch.bool)
    for column, value in fixed_features.items():
        here &= torch.isclose(x[:, column], torch.tensor(value, dtype=x.dtype))
    return float(y[here].max()) if bool(here.any()) else None


def posterior_and_noise_std(model: Model, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """σ_Q(x) of the latent function and the observation-noise σ, on the model's output scale."""
    with torch.no_grad():
        latent = model.posterior(x).variance
        observed = model.posterior(x, observation_noise=True).variance
    return latent.clamp_min(0).sqrt().squeeze(-1), (observed - latent).clamp_min(0).sqrt().squeeze(-1)


def over_exploiting(model: Model, x: torch.Tensor, exploration_ratio: float) -> bool:
    """True when any candidate's σ_Q(x) is below exploration_ratio × noise σ."""
    sigma_q, sigma_noise = posterior_and_noise_std(model, x)
    return bool((sigma_q < exploration_ratio * sigma_noise).any())


def with_inflated_signal_variance(model: Model, factor: float) -> Model:
    """A copy of the GP whose kernel signal variance is multiplied by ``factor``."""
    inflated = copy.deepcopy(model)
    kernels = [m for m in inflated.modules() if hasattr(m, "outputscale") and hasattr(m, "base_kernel")]
    if not kernels:
        raise TypeError("EI-plus needs a GP with a ScaleKernel (signal variance) to modify")
    for kernel in kernels:
        kernel.outputscale = kernel.outputscale * factor
    inflated.eval()
    return inflated


def cost_model(costs: list[list[float]], bounds: torch.Tensor) -> Model:
    """The timing GP: log seconds of each measured trial (rows ``[*params, seconds]``, params
    in the search space's order and units) against its parameters in ``bounds`` (2 × d)."""
    rows = torch.tensor(costs, dtype=torch.double)
    x, log_seconds = rows[:, :-1], rows[:, -1:].clamp_min(1e-3).log()
    model = SingleTaskGP(
        x, log_seconds, input_transform=Normalize(x.shape[-1], bounds=bounds), outcome_transform=Standardize(1)
    )
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    model.eval()
    return model


class PerSecond(AcquisitionFunction):
    """log EI(x) − log μ_S(x): the log of EI per predicted second, for an acquisition
    function returning log EI (BoTorch's ``LogExpectedImprovement``)."""

    def __init__(self, log_ei: AcquisitionFunction, cost: Model) -> None:
        super().__init__(model=log_ei.model)
        self.log_ei, self.cost = log_ei, cost

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        return self.log_ei(X) - self.cost.posterior(X).mean.squeeze(-1).squeeze(-1)


class ExpectedImprovementPlus(Acquisition):
    """Ax ``Acquisition`` that applies the EI-plus over-exploitation rule around EI.

    Options: ``exploration_ratio`` (t_σ), ``incumbent``: ``posterior_mean`` (MATLAB's:
    EI improves on the best posterior mean at the sampled points) or ``observed`` (BoTorch's:
    the best observed value; with a context, the best observed at the trial's slope, or the
    best posterior mean there if none was sampled at it), and ``per_second`` with ``costs`` (rows of the
    measured points' parameters and wall seconds, kept current by ``AxLoop``): EI per
    predicted second. With fewer than two costs, per second is plain EI."""

    #: how often the rule fired in the last ``optimize`` call (for logs and tests)
    retries: int = 0
    #: the signal-variance factors used in the last call, in order
    factors: list[float] = []
    #: the over-exploiting candidates the last call re-chose away from
    rejected: list[torch.Tensor] = []
    #: how many measured costs the timing GP of the last call was fitted on (0: plain EI)
    costs_used: int = 0

    def optimize(self, n: int, search_space_digest: Any, **kwargs: Any):
        ratio = float(self.options.get("exploration_ratio", 0.5))
        base_model = acquisition_model(self)
        n_observed = 0 if self.X_observed is None else int(self.X_observed.shape[0])
        costs = (self.options.get("costs") or []) if self.options.get("per_second") else []
        cost = cost_model(costs, torch.tensor(search_space_digest.bounds).T) if len(costs) > 1 else None
        self.costs_used = len(costs) if cost is not None else 0
        if cost is not None:
            logger.info("EI per second: timing GP fitted on %d measured point(s)", self.costs_used)

        fixed = kwargs.get("fixed_features")
        incumbent_at = at_fixed_features(self.X_observed, fixed)
        observed = self.options.get("incumbent", "posterior_mean") == "observed"
        best_here = None  # with a context, the observed incumbent is the best at this trial's slope
        if n_observed and observed and fixed:
            (data,) = self.surrogate.training_data
            best_here = best_observed_at(data.X, data.Y, fixed)

        def choose(model: Model):
            extra = {}
            if best_here is not None:
                extra["best_f"] = best_here
            elif n_observed and (not observed or fixed):  # MATLAB's, or nothing measured at this slope
                extra["best_f"] = best_posterior_mean(model, incumbent_at)
            per_second = None if cost is None else (lambda log_ei: PerSecond(log_ei, cost))
            with acquisition_on(self, model, wrap=per_second, **extra):
                return super(ExpectedImprovementPlus, self).optimize(n, search_space_digest, **kwargs)

        candidates, values, weights = choose(base_model)
        self.retries, self.factors, self.rejected = 0, [], []
        for factor in inflation_factors(n_observed):
            if not over_exploiting(base_model, candidates, ratio):
                break
            self.retries += 1
            self.factors.append(factor)
            self.rejected.append(candidates.detach().clone())
            candidates, values, weights = choose(with_inflated_signal_variance(base_model, factor))
        if self.retries:
            logger.info("EI-plus: over-exploiting point re-chosen %d time(s)", self.retries)
        return candidates, values, weights


register_acquisition(ExpectedImprovementPlus)  # so the Ax experiment, with its generator runs, saves to JSON
