"""The generation strategy: K_S Sobol seed points (no centre point), then a GP with K_A."""

from __future__ import annotations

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

from allibot.config.schema import ACQUISITIONS, STRATEGIES
from allibot.optim.ei_plus import ExpectedImprovementPlus

ACQUISITION_CLASSES = {
    "ei_plus": LogExpectedImprovement,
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


def gp_node(acquisition: str, dims: int, exploration_ratio: float) -> GenerationNode:
    # bayesopt's GP: ARD Matérn 5/2 times a signal variance.
    model = ModelConfig(
        botorch_model_class=SingleTaskGP,
        covar_module_class=ScaleMaternKernel,
        covar_module_options={"ard_num_dims": dims},
        name="matern52",
    )
    kwargs = {
        "surrogate_spec": SurrogateSpec(model_configs=[model]),
        "botorch_acqf_class": ACQUISITION_CLASSES[acquisition],
    }
    if acquisition == "ei_plus":
        kwargs["acquisition_class"] = ExpectedImprovementPlus
        kwargs["acquisition_options"] = {"exploration_ratio": exploration_ratio}
    return GenerationNode(
        name=GP_NODE,
        generator_specs=[GeneratorSpec(generator_enum=Generators.BOTORCH_MODULAR, generator_kwargs=kwargs)],
        # A noisy objective may be sampled twice at one point; EI-plus itself moves off an
        # over-exploited one. Deduplication would silently swap in a Sobol point instead.
        should_deduplicate=False,
    )


def build_strategy(
    strategy: str, acquisition: str, n_seed: int, dims: int, seed: int, exploration_ratio: float
) -> GenerationStrategy:
    """``strategy``: ``bo`` (Sobol then GP), ``sobol`` or ``random`` (the comparison baselines)."""
    if strategy == "bo":
        nodes = [sobol_node(n_seed, seed, then=GP_NODE), gp_node(acquisition, dims, exploration_ratio)]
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
