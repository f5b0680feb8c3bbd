"""The one place allibot reaches into Ax internals, for what Ax 1.3 has no public API for.

EI-plus re-chooses a point with a modified GP: that needs the ``Acquisition``'s model
and a rebuilt BoTorch acquisition function on another model, which Ax keeps private.
``tests/test_ax_private.py`` checks every name used here and fails naming the installed
Ax version if an upgrade moves them.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from typing import Any

from ax.adapter.registry import Generators
from ax.generation_strategy.generation_strategy import GenerationStrategy
from ax.generators.torch.botorch_modular.acquisition import Acquisition
from botorch.acquisition import AcquisitionFunction
from botorch.models.model import Model

TESTED_AX = "1.3"  # the Ax minor version these internals were read from


def acquisition_model(acquisition: Acquisition) -> Model:
    """The (subset) GP the acquisition function is built on."""
    return acquisition._model


@contextmanager
def acquisition_on(
    acquisition: Acquisition,
    model: Model,
    wrap: Callable[[AcquisitionFunction], AcquisitionFunction] | None = None,
    **acqf_options: Any,
) -> Iterator[None]:
    """Within the block, ``acquisition`` optimizes its acquisition function built on ``model``
    (with ``acqf_options`` added to the BoTorch options, e.g. ``best_f``, and wrapped in
    ``wrap`` if given, e.g. divided by a cost).

    Both the model and the BoTorch acquisition function are restored afterwards, so a
    re-choice with an inflated kernel leaves nothing inflated behind."""
    saved_model, saved_acqf = acquisition._model, acquisition.acqf
    acqf_class, options = acquisition.botorch_acqf_classes_with_options[0]
    acquisition._model = model
    try:
        options = {**options, **acqf_options}
        acqf = acquisition._construct_botorch_acquisition(acqf_class, options, model)
        acquisition.acqf = acqf if wrap is None else wrap(acqf)
        yield
    finally:
        acquisition._model, acquisition.acqf = saved_model, saved_acqf


def fitted_model(strategy: GenerationStrategy, node: str) -> Model | None:
    """The BoTorch model the node's generator last fitted (None before its first fit).

    Ax's ``Client`` exposes predictions, not the fitted model's hyper-parameters (the
    weight a prior was given)."""
    (spec,) = strategy.nodes_by_name[node].generator_specs
    adapter = spec._fitted_adapter
    return None if adapter is None else adapter.generator.surrogate.model


def refit_current_node(strategy: GenerationStrategy) -> None:
    """Fit the current node's model to every trial with data, as Ax does itself before
    it predicts a hypervolume.

    ``Client.get_best_parameterization`` predicts with the model fitted when the last
    trial was generated, which has not seen that trial's result: when the last trial
    was the best, the model's best was the one before it (measured on 5-D gaits)."""
    refit_node(strategy, strategy.current_node_name)


def resume_at_node(strategy: GenerationStrategy, node: str) -> None:
    """Make ``node`` the strategy's current node, as it was when it generated the last trial.

    Ax moves to the next node only when it generates, so an experiment rebuilt from its
    trials (a resume) is still at the first node, Sobol. A run resumed after its budget
    (killed in the confirmation) then predicted with no model at all, and took the best
    observed point for the model's best."""
    strategy._curr = strategy.nodes_by_name[node]


def draw_on_after(strategy: GenerationStrategy, drawn: Mapping[str, int], dims: int) -> None:
    """Start each quasi-random or random node's generator (Sobol, uniform) after the points it
    drew before, ``drawn[node]`` of ``dims`` tuned parameters each: where the run that drew
    them left it.

    Ax keeps a generator's position in the generator runs it made, and an experiment rebuilt
    from the record's trials (a resume) has none: the generator started again at its first
    point. Its deduplication then let every resume draw each interrupted point once more,
    for it forgets a failed trial's point even where a completed trial has the same."""
    for name, node in strategy.nodes_by_name.items():
        (spec,) = node.generator_specs
        if spec.generator_enum in (Generators.SOBOL, Generators.UNIFORM):
            per_point = dims if spec.generator_enum is Generators.UNIFORM else 1  # it counts numbers, not points
            spec.generator_kwargs["init_position"] = drawn.get(name, 0) * per_point


def refit_node(strategy: GenerationStrategy, node: str) -> Any:
    """The named node's adapter, its model fitted now on every trial with data (its ``predict`` is
    Ax's, in the experiment's units).

    ``Client.predict`` predicts with the *current* node; a contextual run's recommendations
    need the GP whatever generated the last trial (a budget of Sobol points only, too)."""
    generation_node = strategy.nodes_by_name[node]
    generation_node._fit(experiment=strategy.experiment)
    (spec,) = generation_node.generator_specs
    return spec._fitted_adapter


def set_acquisition_options(strategy: GenerationStrategy, node: str, **options: Any) -> None:
    """Add ``options`` to the acquisition options the GP node's generator is built with.

    Ax has no public way to hand a generator data besides the experiment's (EI per second
    needs the trials' costs). A new dict, not an update in place: Ax refits a generator
    whose arguments changed identity, so the next ``gen`` sees the options."""
    (spec,) = strategy.nodes_by_name[node].generator_specs
    kwargs = spec.generator_kwargs
    kwargs["acquisition_options"] = {**kwargs.get("acquisition_options", {}), **options}
