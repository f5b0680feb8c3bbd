"""The generation strategy: K_S Sobol seed points (no centre point), then a GP with K_A
(with two objectives, with qLogNEHVI)."""

from __future__ import annotations

from ax.adapter.registry import Generators
from ax.core.trial_status import TrialStatus
from ax.generation_strategy.generation_strategy import GenerationNode, GenerationStrategy
from ax.generation_strategy.generator_spec import GeneratorSpec
from ax.generation_strategy.transition_criterion import MinTrials
from ax.generators.torch.botorch_modular.kernels import ScaleMaternKernel
from ax.generators.torch.botorch_modular.surrogate import ModelConfig, SurrogateSpec
from ax.storage.botorch_modular_registry import register_acquisition_function, register_model
from ax.utils.stats.model_fit_stats import LOG_LIKELIHOOD
from botorch.acquisition import (
    LogExpectedImprovement,
    ProbabilityOfImprovement,
    UpperConfidenceBound,
    qLogNoisyExpectedImprovement,
)
from botorch.acquisition.multi_objective.logei import qLogNoisyExpectedHypervolumeImprovement
from botorch.models import SingleTaskGP
from botorch.models.model import Model

from allibot.config.schema import Acquisition, Incumbent, OptimizerConfig, Strategy, Transfer
from allibot.optim.ei_plus import ExpectedImprovementPlus
from allibot.optim.kernel import DEFAULT_PRIORS, KernelPriors, kernel_options
from allibot.optim.prior_gp import PriorGP, landscape_weight
from allibot.optim.priors import PriorPoints
from allibot.optim.settings import MULTI_OBJECTIVE_ACQUISITION
from allibot.optim.task_gp import TaskGP, task_correlation
from allibot.record.results import GP_GENERATOR, SOBOL_GENERATOR

ACQUISITION_CLASSES = {
    Acquisition.ei_plus: LogExpectedImprovement,
    # divided by the predicted cost in ExpectedImprovementPlus
    Acquisition.ei_per_second_plus: LogExpectedImprovement,
    Acquisition.ei: LogExpectedImprovement,
    Acquisition.nei: qLogNoisyExpectedImprovement,
    Acquisition.ucb: UpperConfidenceBound,
    Acquisition.pi: ProbabilityOfImprovement,
}
ACQUISITIONS = tuple(Acquisition)
# Ax's JSON store knows only some BoTorch classes: without these, saving the experiment
# at the end of a run that had a UCB or PI trial failed.
assert tuple(ACQUISITION_CLASSES) == ACQUISITIONS  # the names the config accepts, each implemented
for _acqf in ACQUISITION_CLASSES.values():
    register_acquisition_function(_acqf)
register_model(PriorGP)  # likewise for the GPs with a prior (optimizer.prior)
register_model(TaskGP)
# Two objectives: the log noisy expected hypervolume improvement (Daulton et al. 2021; Ament et al.
# 2023), Ax's own choice for a few objectives; EI-plus's rule is defined for one objective only.
register_acquisition_function(qLogNoisyExpectedHypervolumeImprovement)


PLUS_ACQUISITIONS = (Acquisition.ei_plus, Acquisition.ei_per_second_plus)  # with MATLAB's over-exploitation rule
PER_SECOND = Acquisition.ei_per_second_plus  # EI per predicted second of evaluation, the costs from AxLoop

# The generation nodes' names, as the record's trials show them.
SOBOL_NODE, GP_NODE = SOBOL_GENERATOR, GP_GENERATOR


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
    acquisition: str,
    dims: int,
    exploration_ratio: float,
    incumbent: Incumbent = OptimizerConfig.incumbent,
    priors: KernelPriors = DEFAULT_PRIORS,
    prior: PriorPoints | None = None,
    bounds: list[tuple[float, float]] | None = None,
    transfer: Transfer = OptimizerConfig.transfer,
) -> GenerationNode:
    """bayesopt's GP (``allibot.optim.kernel``), one per objective; ``acquisition`` one of ACQUISITIONS,
    or MULTI_OBJECTIVE_ACQUISITION for two objectives. With ``prior`` (and the search space's
    ``bounds``, [low, high] per parameter) also the GP that carries it, by ``transfer``: the
    GP whose mean is the prior's landscape (``allibot.optim.prior_gp``) or the multi-task GP
    over the prior's points and the robot's (``allibot.optim.task_gp``); Ax keeps, before
    every trial, the better of that one and the cold one."""
    options = kernel_options(dims, priors)
    cold = ModelConfig(
        botorch_model_class=SingleTaskGP,
        covar_module_class=ScaleMaternKernel,
        covar_module_options=options,
        name="matern52",
    )
    spec = SurrogateSpec(model_configs=[cold])
    if prior is not None:
        informed = ModelConfig(
            botorch_model_class=TaskGP if transfer == Transfer.mtgp else PriorGP,
            # Plain lists: Ax saves the generator's options with the experiment (JSON).
            model_options={
                "prior_x": [list(x) for x in prior.x],
                "prior_y": list(prior.y),
                "bounds": [[low for low, _ in bounds], [high for _, high in bounds]],
            },
            covar_module_class=ScaleMaternKernel,
            covar_module_options=options,
            name=f"matern52+{transfer}",
        )
        # Before every GP trial Ax fits both and keeps the one whose leave-one-out predictions
        # of this robot's points are the more likely: a prior they contradict is set aside.
        spec = SurrogateSpec(model_configs=[informed, cold], eval_criterion=LOG_LIKELIHOOD, num_folds=None)
    acqf_class = (
        qLogNoisyExpectedHypervolumeImprovement
        if acquisition == MULTI_OBJECTIVE_ACQUISITION
        else ACQUISITION_CLASSES[acquisition]
    )
    kwargs = {"surrogate_spec": spec, "botorch_acqf_class": acqf_class}
    if acquisition in PLUS_ACQUISITIONS:
        kwargs["acquisition_class"] = ExpectedImprovementPlus
        kwargs["acquisition_options"] = {
            "exploration_ratio": exploration_ratio,
            "incumbent": str(incumbent),  # Ax saves the options with the experiment: plain JSON
            "per_second": acquisition == PER_SECOND,
        }
    return GenerationNode(
        name=GP_NODE,
        generator_specs=[GeneratorSpec(generator_enum=Generators.BOTORCH_MODULAR, generator_kwargs=kwargs)],
        # A noisy objective may be sampled twice at one point; EI-plus itself moves off an
        # over-exploited one. Deduplication would silently swap in a Sobol point instead.
        should_deduplicate=False,
    )


def prior_weight(model: Model) -> float:
    """The weight a fitted GP of ``gp_node`` gives the prior: the landscape's w (``PriorGP``),
    the correlation of the prior's task with the robot's (``TaskGP``), 0 for the cold GP."""
    return next((w for w in (landscape_weight(model), task_correlation(model)) if w is not None), 0.0)


def build_strategy(
    strategy: Strategy,
    acquisition: str,
    n_seed: int,
    dims: int,
    seed: int,
    exploration_ratio: float,
    incumbent: Incumbent = OptimizerConfig.incumbent,
    priors: KernelPriors = DEFAULT_PRIORS,
    prior: PriorPoints | None = None,
    bounds: list[tuple[float, float]] | None = None,
    transfer: Transfer = OptimizerConfig.transfer,
) -> GenerationStrategy:
    """``strategy``: ``bo`` (Sobol then GP), ``sobol`` or ``random`` (the comparison baselines)."""
    if strategy == Strategy.bo:
        gp = gp_node(acquisition, dims, exploration_ratio, incumbent, priors, prior, bounds, transfer)
        nodes = [sobol_node(n_seed, seed, then=GP_NODE), gp]
        return GenerationStrategy(name=f"Sobol+GP:{acquisition}", nodes=nodes)
    if strategy == Strategy.sobol:
        return GenerationStrategy(name="Sobol", nodes=[sobol_node(n_seed, seed, then=None)])
    if strategy == Strategy.random:
        node = GenerationNode(
            name="Random",
            generator_specs=[GeneratorSpec(generator_enum=Generators.UNIFORM, generator_kwargs={"seed": seed})],
            should_deduplicate=True,
        )
        return GenerationStrategy(name="Random", nodes=[node])
    raise ValueError(f"optimizer.strategy: '{strategy}' is unknown; allowed: {', '.join(Strategy)}")
