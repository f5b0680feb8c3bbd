"""The generation strategy: K_S Sobol seed points (no centre point), then a GP with K_A."""

from __future__ import annotations

import math

from ax.adapter.registry import Generators
from ax.core.trial_status import TrialStatus
from ax.generation_strategy.generation_strategy import GenerationNode, GenerationStrategy
from ax.generation_strategy.generator_spec import GeneratorSpec
from ax.generation_strategy.transition_criterion import MinTrials
from ax.generators.torch.botorch_modular.kernels import ScaleMaternKernel
from ax.generators.torch.botorch_modular.surrogate import ModelConfig, SurrogateSpec
from ax.storage.botorch_modular_registry import register_acquisition_function
from botorch.acquisition import (
    LogExpectedImprovement,
    ProbabilityOfImprovement,
    UpperConfidenceBound,
    qLogNoisyExpectedImprovement,
)
from botorch.models import SingleTaskGP
from gpytorch.priors import GammaPrior, LogNormalPrior

from allibot.config.schema import ACQUISITIONS, STRATEGIES
from allibot.optim.ei_plus import ExpectedImprovementPlus

ACQUISITION_CLASSES = {
    "ei_plus": LogExpectedImprovement,
    "ei_per_second_plus": LogExpectedImprovement,  # divided by the predicted cost in ExpectedImprovementPlus
    "ei": LogExpectedImprovement,
    "nei": qLogNoisyExpectedImprovement,
    "ucb": UpperConfidenceBound,
    "pi": ProbabilityOfImprovement,
}
# Ax's JSON store knows only some BoTorch classes: without these, saving the experiment
# after the first UCB or PI trial failed (ax_experiment.json is written after every trial).
assert tuple(ACQUISITION_CLASSES) == ACQUISITIONS  # the names the config accepts, each implemented
for _acqf in ACQUISITION_CLASSES.values():
    register_acquisition_function(_acqf)


PLUS_ACQUISITIONS = ("ei_plus", "ei_per_second_plus")  # with MATLAB's over-exploitation rule
PER_SECOND = "ei_per_second_plus"  # EI per predicted second of evaluation, the costs from AxLoop

SOBOL_NODE, GP_NODE = "Sobol", "GP"  # the generation nodes' names, as the record's trials show them


def sobol_node(n_seed: int, seed: int, then: str | None) -> GenerationNode:
    """Sobol draws until ``n_seed`` trials with data exist besides the baseline (attached first).

    Failed trials do not count: an interrupted seed point (told to Ax as failed, see
    ``AxLoop.abandon``) or one whose every run failed is replaced by another Sobol point.
    """
    transitions = []
    if then is not None:
        transitions.append(
            MinTrials(
                threshold=n_seed + 1,
                transition_to=then,
                use_all_trials_in_exp=True,
                not_in_statuses=[TrialStatus.ABANDONED, TrialStatus.FAILED],
            )
        )
    return GenerationNode(
        name=SOBOL_NODE,
        generator_specs=[GeneratorSpec(generator_enum=Generators.SOBOL, generator_kwargs={"seed": seed})],
        transition_criteria=transitions,
        should_deduplicate=True,
    )


def gp_node(
    acquisition: str, dims: int, exploration_ratio: float, incumbent: str = "posterior_mean", priors: bool = True
) -> GenerationNode:
    """bayesopt's GP, ARD Matérn 5/2 times a signal variance, with weak priors on both.

    Without priors the maximum-likelihood length-scales degenerate on a handful of points
    (some at 10²-10³, the parameter ignored; others at 0.08 of the box), and on 5-D gaits the
    GP stays stuck near the baseline. The priors are BoTorch's: a log-normal length-scale
    prior whose median grows with √d (Hvarfner et al. 2024) and a Gamma(2, 0.15) signal
    variance (docs/optimizer.md, "Surrogate").
    """
    options: dict = {"ard_num_dims": dims}
    if priors:
        options["lengthscale_prior"] = LogNormalPrior(loc=math.sqrt(2) + math.log(dims) / 2, scale=math.sqrt(3))
        options["outputscale_prior"] = GammaPrior(2.0, 0.15)
    model = ModelConfig(
        botorch_model_class=SingleTaskGP,
        covar_module_class=ScaleMaternKernel,
        covar_module_options=options,
        name="matern52",
    )
    kwargs = {
        "surrogate_spec": SurrogateSpec(model_configs=[model]),
        "botorch_acqf_class": ACQUISITION_CLASSES[acquisition],
    }
    if acquisition in PLUS_ACQUISITIONS:
        kwargs["acquisition_class"] = ExpectedImprovementPlus
        kwargs["acquisition_options"] = {
            "exploration_ratio": exploration_ratio,
            "incumbent": incumbent,
            "per_second": acquisition == PER_SECOND,
        }
    return GenerationNode(
        name=GP_NODE,
        generator_specs=[GeneratorSpec(generator_enum=Generators.BOTORCH_MODULAR, generator_kwargs=kwargs)],
        # A noisy objective may be sampled twice at one point; EI-plus itself moves off an
        # over-exploited one. Deduplication would silently swap in a Sobol point instead.
        should_deduplicate=False,
    )


def build_strategy(
    strategy: str,
    acquisition: str,
    n_seed: int,
    dims: int,
    seed: int,
    exploration_ratio: float,
    incumbent: str = "posterior_mean",
    priors: bool = True,
) -> GenerationStrategy:
    """``strategy``: ``bo`` (Sobol then GP), ``sobol`` or ``random`` (the comparison baselines)."""
    if strategy == "bo":
        gp = gp_node(acquisition, dims, exploration_ratio, incumbent, priors)
        nodes = [sobol_node(n_seed, seed, then=GP_NODE), gp]
        return GenerationStrategy(name=f"Sobol+GP:{acquisition}", nodes=nodes)
    if strategy == "sobol":
        return GenerationStrategy(name="Sobol", nodes=[sobol_node(n_seed, seed, then=None)])
    if strategy == "random":
        node = GenerationNode(
            name="Random",
            generator_specs=[GeneratorSpec(generator_enum=Generators.UNIFORM, generator_kwargs={"seed": seed})],
            should_deduplicate=True,
        )
        return GenerationStrategy(name="Random", nodes=[node])
    raise ValueError(f"optimizer.strategy: '{strategy}' is unknown; allowed: {', '.join(STRATEGIES)}")
