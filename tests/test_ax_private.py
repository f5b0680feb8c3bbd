"""The Ax internals behind ``allibot/optim/ax_private.py`` are still where the adapter reads them.

If an Ax upgrade moves them, these tests fail naming the installed version, before
EI-plus silently stops re-choosing points.
"""

from __future__ import annotations

import copy

import ax
import pytest
from ax.api.client import Client
from ax.api.configs import RangeParameterConfig
from ax.generation_strategy.generation_strategy import GenerationStrategy
from ax.generators.torch.botorch_modular.acquisition import Acquisition

from allibot.config.schema import Strategy
from allibot.optim.ax_private import (
    TESTED_AX,
    acquisition_model,
    acquisition_on,
    draw_on_after,
    set_acquisition_options,
)
from allibot.optim.strategy import build_strategy, gp_node, sobol_node

UPGRADE_HINT = (
    f"Ax {ax.__version__} (the adapter was written against {TESTED_AX}): re-check allibot/optim/ax_private.py"
)
seen: dict[str, object] = {}


class ProbeAcquisition(Acquisition):
    """Swaps in a copy of its model, as EI-plus does, and records what it saw."""

    def optimize(self, n, search_space_digest, **kwargs):
        model, acqf = acquisition_model(self), self.acqf
        other = copy.deepcopy(model)
        with acquisition_on(self, other, wrap=lambda built: ("wrapped", built)):
            seen["inside_model"], (seen["wrapped"], built) = acquisition_model(self), self.acqf
            seen["inside_acqf_model"] = built.model
        seen["options"] = dict(self.options)
        seen["restored"] = acquisition_model(self) is model and self.acqf is acqf
        seen["other"] = other
        return super().optimize(n, search_space_digest, **kwargs)


def test_the_installed_ax_is_the_minor_version_the_adapter_was_read_from():
    assert ax.__version__.startswith(TESTED_AX), UPGRADE_HINT


def test_every_private_name_the_adapter_uses_exists_on_a_live_acquisition():
    client = Client(random_seed=0)
    client.configure_experiment(
        parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in ("a", "b")]
    )
    client.configure_optimization(objective="f")
    probe = gp_node("ei", 2, 0.5)
    probe.generator_specs[0].generator_kwargs["acquisition_class"] = ProbeAcquisition
    strategy = GenerationStrategy(name="probe", nodes=[sobol_node(3, 0, then="GP"), probe])
    client.set_generation_strategy(strategy)
    try:
        for n in range(5):  # four Sobol points (K_S + 1: no baseline here), then a GP step through the probe
            set_acquisition_options(strategy, "GP", costs=[[0.5, 0.5, float(n)]])
            ((index, p),) = client.get_next_trials(max_trials=1).items()
            client.complete_trial(trial_index=index, raw_data={"f": (p["a"] - p["b"], 0.01)})
    except AttributeError as exc:
        pytest.fail(f"{UPGRADE_HINT}: {exc}")
    assert seen, "the probe acquisition never ran"
    assert seen["inside_model"] is seen["other"] and seen["inside_acqf_model"] is seen["other"], UPGRADE_HINT
    assert seen["restored"] and seen["wrapped"] == "wrapped", UPGRADE_HINT
    # Options set after the node was built reach the acquisition of the next step (EI per second's costs).
    assert seen["options"]["costs"] == [[0.5, 0.5, 4.0]], UPGRADE_HINT


@pytest.mark.parametrize("strategy", [Strategy.sobol, Strategy.random])
def test_a_rebuilt_experiments_generator_draws_on_where_the_first_left_off(strategy):
    """As a resume rebuilds it: the first point measured, the second interrupted (told Ax as
    failed) and then measured; the next point drawn is the uninterrupted run's third, not
    the second again."""

    def client_with_strategy() -> tuple[Client, GenerationStrategy]:
        client = Client(random_seed=0)
        client.configure_experiment(
            parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in "abc"]
        )
        client.configure_optimization(objective="f")
        built = build_strategy(strategy, "ei", 99, 3, seed=0, exploration_ratio=0.5)
        client.set_generation_strategy(built)
        return client, built

    def measured(client: Client, index: int, p: dict) -> None:
        client.complete_trial(trial_index=index, raw_data={"f": (p["a"], 0.01)})

    first, _ = client_with_strategy()
    uninterrupted = []
    for _ in range(3):
        ((index, p),) = first.get_next_trials(max_trials=1).items()
        measured(first, index, p)
        uninterrupted.append(p)
    rebuilt, built = client_with_strategy()
    measured(rebuilt, rebuilt.attach_trial(parameters=uninterrupted[0]), uninterrupted[0])
    rebuilt.mark_trial_failed(trial_index=rebuilt.attach_trial(parameters=uninterrupted[1]))
    measured(rebuilt, rebuilt.attach_trial(parameters=uninterrupted[1]), uninterrupted[1])
    (node,) = built.nodes_by_name
    draw_on_after(built, {node: 2}, 3)
    ((_, p),) = rebuilt.get_next_trials(max_trials=1).items()
    assert p == uninterrupted[2], UPGRADE_HINT


def test_the_models_best_has_seen_the_last_trial(compose):
    """A last trial better than the rest is the model's best: the model that predicts is
    refitted first (``refit_current_node``). The one fitted when the last trial was
    generated had not seen its result, and picked the best trial before it."""
    from allibot.optim.ax_loop import AxLoop
    from allibot.record.results import PointSummary

    loop = AxLoop.of(compose("optimizer.max_evaluations=12"))
    center = {"A_K": 22.5, "A_B": 22.5, "T": 4.5}

    def speed(p: dict[str, float]) -> float:  # a smooth bowl, 6 cm/s at the centre of the box
        return 6.0 - 4 * sum(((p[n] - c) / c) ** 2 for n, c in center.items())

    baseline = {"A_K": 20.0, "A_B": 20.0, "T": 4.5}
    loop.attach_baseline(PointSummary(params=baseline, mean_speed_cm_s=speed(baseline)))
    best_so_far = 0.0
    for _ in range(8):  # 3 Sobol points, then 5 GP points
        index, params, generator = loop.next_trial()
        best_so_far = max(best_so_far, speed(params))
        loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params)), generator)
    corner = {"A_K": 30.0, "A_B": 30.0, "T": 3.0}  # where the bowl is low: the old model predicts little
    last = loop.client.attach_trial(parameters=corner)
    loop.tell(last, PointSummary(params=corner, mean_speed_cm_s=best_so_far + 0.5), "GP")
    best = loop.best_model()
    assert best is not None and best.index == last, UPGRADE_HINT
    assert best.predicted_speed_cm_s == pytest.approx(best_so_far + 0.5, abs=0.2), UPGRADE_HINT


def test_a_replayed_record_recommends_what_the_run_recommended(compose):
    """A run resumed after its budget (killed in the confirmation) predicts with the GP as the
    interrupted run did: the rebuilt strategy is at the node of the last trial
    (``resume_at_node``), not at Sobol, where Ax leaves a strategy that has not generated."""
    from types import SimpleNamespace

    from allibot.optim.ax_loop import AxLoop
    from allibot.record.results import Baseline, PointSummary, Trial, TrialStatus

    cfg = compose("optimizer.max_evaluations=7")
    loop = AxLoop.of(cfg)
    baseline = PointSummary(params={"A_K": 20.0, "A_B": 20.0, "T": 4.5}, mean_speed_cm_s=4.0, sem_cm_s=0.05)
    loop.attach_baseline(baseline)
    trials = []
    for _ in range(7):  # 3 Sobol points, then 4 GP points, noisy as measured points are
        index, params, generator = loop.next_trial()
        speed = 2.0 + params["A_B"] / 10 - (params["T"] - 3.5) ** 2 / 4
        point = PointSummary(params=params, mean_speed_cm_s=speed, sem_cm_s=0.05)
        trial = Trial(measurement=point, status=TrialStatus.COMPLETED, generator=generator)
        loop.tell(index, point, generator)
        trials.append(trial)
    expected = loop.best_model()
    resumed = AxLoop.of(cfg)
    resumed.replay(SimpleNamespace(baseline=Baseline(measurement=baseline), trials=trials))
    assert resumed.strategy.current_node_name == "GP", UPGRADE_HINT
    got = resumed.best_model()
    assert got is not None and expected is not None
    assert (got.index, got.params) == (expected.index, expected.params)
    assert got.predicted_sem_cm_s is not None  # a model's prediction, not the observed mean
    assert got.predicted_speed_cm_s == pytest.approx(expected.predicted_speed_cm_s, rel=1e-3)
