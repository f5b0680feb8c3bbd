"""Every value of the optimizer's choices runs at least once in the default suite (issue 35).

``optimizer.acquisition``, ``optimizer.incumbent``, ``optimizer.noise`` and ``optimizer.strategy``
run in this process on synthetic points, no simulator: the loop a run builds (``AxLoop.of``) over
the trot's box, its first GP trial (or the strategy's points) generated and told back. Each test
also checks what a wrong wiring would change: the BoTorch acquisition function that chose the point,
the incumbent EI improves on, the GP's likelihood, the generators in order. Ax optimizes the
acquisition with 2 restarts on 32 raw samples here (20 and 1024 in a run): what is wired does not
change, and a GP trial takes about a second instead of ten.

The presets, robots, launchers and backends: ``tests/test_every_config.py``.
"""

from __future__ import annotations

import pytest
from ax.generators.torch.botorch_modular.acquisition import Acquisition as AxAcquisition
from gpytorch.likelihoods import FixedNoiseGaussianLikelihood, GaussianLikelihood
from torch.quasirandom import SobolEngine

from allibot.config.schema import Acquisition, Incumbent, LengthscalePrior, NoiseModel, Strategy, Transfer
from allibot.optim.ax_loop import AxLoop
from allibot.optim.ax_private import acquisition_model, fitted_model
from allibot.optim.ei_plus import best_posterior_mean
from allibot.optim.prior_gp import PriorGP
from allibot.optim.priors import PriorPoints
from allibot.optim.strategy import GP_NODE
from allibot.optim.task_gp import TaskGP
from allibot.record.results import PointSummary

BASELINE = {"A_K": 20.0, "A_B": 20.0, "T": 4.5}  # the trot's gait.params
CENTRE = {"A_K": 22.5, "A_B": 22.5, "T": 4.5}  # of its box, gait.search_space
CHEAP_ACQUISITION_SEARCH = {"model_gen_options": {"optimizer_kwargs": {"num_restarts": 2, "raw_samples": 32}}}


def speed(p: dict[str, float]) -> float:
    """A smooth bowl, 6 cm/s at the centre of the box."""
    return 6.0 - 4 * sum(((p[n] - c) / c) ** 2 for n, c in CENTRE.items())


def loop_for(compose, *overrides: str) -> AxLoop:
    """The loop a run with ``overrides`` builds, its GP's acquisition optimized cheaply."""
    loop = AxLoop.of(compose(*overrides))
    if GP_NODE in loop.strategy.nodes_by_name:
        (spec,) = loop.strategy.nodes_by_name[GP_NODE].generator_specs
        spec.generator_gen_kwargs = CHEAP_ACQUISITION_SEARCH
    return loop


def inside(loop: AxLoop, params: dict[str, float]) -> bool:
    return set(params) == set(loop.space) and all(lo <= params[n] <= hi for n, (lo, hi) in loop.space.items())


def completed(loop: AxLoop, index: int) -> bool:
    summary = loop.client.summarize()
    return summary.loc[summary["trial_index"] == index, "trial_status"].item() == "COMPLETED"


@pytest.fixture
def optimized(monkeypatch):
    """What each acquisition optimization saw: its Ax acquisition, its BoTorch function, the
    incumbent (``best_f``, where it has one), the best posterior mean and the best observed value."""
    seen: list[dict] = []
    optimize = AxAcquisition.optimize

    def spy(self, *args, **kwargs):
        model = acquisition_model(self)
        seen.append(
            {
                "acquisition": type(self).__name__,
                "function": type(self.acqf).__name__,
                "best_f": None if getattr(self.acqf, "best_f", None) is None else float(self.acqf.best_f),
                "best_posterior_mean": best_posterior_mean(model, self.X_observed),
                "best_observed": float(self.surrogate.training_data[0].Y.max()),
            }
        )
        return optimize(self, *args, **kwargs)

    monkeypatch.setattr(AxAcquisition, "optimize", spy)
    return seen


# What chooses each GP point: Ax's acquisition (EI-plus's rule, or none) and BoTorch's function.
CHOOSERS = {
    Acquisition.ei_plus: ("ExpectedImprovementPlus", "LogExpectedImprovement"),
    Acquisition.ei_per_second_plus: ("ExpectedImprovementPlus", "PerSecond"),  # log EI − log predicted seconds
    Acquisition.ei: ("Acquisition", "LogExpectedImprovement"),
    Acquisition.nei: ("Acquisition", "qLogNoisyExpectedImprovement"),
    Acquisition.ucb: ("Acquisition", "UpperConfidenceBound"),
    Acquisition.pi: ("Acquisition", "ProbabilityOfImprovement"),
}


def test_every_acquisition_has_its_expected_chooser():
    assert set(CHOOSERS) == set(Acquisition)


@pytest.mark.parametrize("acquisition", list(Acquisition))
def test_every_acquisition_chooses_a_gp_point_inside_the_box_with_its_own_function(
    compose, optimized, acquisition
):
    loop = loop_for(compose, f"optimizer.acquisition={acquisition}", "optimizer.seed_points=1")
    loop.attach_baseline(PointSummary(params=BASELINE, mean_speed_cm_s=speed(BASELINE), seconds=8.0))
    generators = []
    for _ in range(2):  # K_S = 1 Sobol point, then the GP
        index, params, generator = loop.next_trial()
        assert inside(loop, params), params
        loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params), seconds=6.0), generator)
        assert completed(loop, index)
        generators.append(generator)
    assert generators == ["Sobol", "GP"]
    assert [(s["acquisition"], s["function"]) for s in optimized] == [CHOOSERS[acquisition]]


def replicated_points(loop: AxLoop, sems: tuple[float | None, ...] = (None,) * 4) -> None:
    """The baseline measured three times, 4, 5 and 6 cm/s (the GP sees noise), and one point more;
    with ``sems``, the standard errors of the four."""
    for speed_cm_s, sem in zip((5.0, 4.0, 6.0), sems[:3], strict=True):
        point = PointSummary(params=BASELINE, mean_speed_cm_s=speed_cm_s, sem_cm_s=sem)
        if speed_cm_s == 5.0:
            loop.attach_baseline(point)
        else:
            loop.tell(loop.client.attach_trial(parameters=BASELINE), point, "Sobol")
    other = {"A_K": 28.0, "A_B": 16.0, "T": 3.5}
    loop.tell(
        loop.client.attach_trial(parameters=other),
        PointSummary(params=other, mean_speed_cm_s=3.0, sem_cm_s=sems[3]),
        "Sobol",
    )


@pytest.mark.parametrize("incumbent", list(Incumbent))
def test_each_incumbent_is_the_one_ei_plus_improves_on(compose, optimized, incumbent):
    """Three runs of one point at 4, 5 and 6 cm/s: the posterior mean there is near 5, the best
    observed value 6. EI-plus improves on the first with ``posterior_mean`` (MATLAB's), the second
    with ``observed``."""
    loop = loop_for(compose, f"optimizer.incumbent={incumbent}", "optimizer.seed_points=1")
    replicated_points(loop)
    index, params, generator = loop.next_trial()
    assert generator == "GP" and inside(loop, params)
    loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params)), generator)
    assert completed(loop, index)
    (seen,) = optimized
    # On the GP's (standardized) scale, one observed standard deviation is about 1.
    assert seen["best_observed"] - seen["best_posterior_mean"] > 0.3, seen
    expected = seen["best_posterior_mean"] if incumbent == Incumbent.posterior_mean else seen["best_observed"]
    assert seen["best_f"] == pytest.approx(expected, abs=1e-6), seen


@pytest.mark.parametrize("noise", list(NoiseModel))
def test_each_noise_model_reaches_the_gp(compose, noise):
    """``fitted``: one noise level, learned (a ``GaussianLikelihood``). ``measured``: each point's
    standard error, fixed (a ``FixedNoiseGaussianLikelihood``), here 0.1, 0.2 and 0.4 cm/s, so the
    noise variances stand 1 : 4 : 16 on any scale."""
    loop = loop_for(compose, f"optimizer.noise={noise}", "optimizer.seed_points=1")
    replicated_points(loop, sems=(0.1, 0.2, 0.4, 0.1))
    index, params, generator = loop.next_trial()
    assert generator == "GP" and inside(loop, params)
    loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params), sem_cm_s=0.1), generator)
    assert completed(loop, index)
    likelihood = fitted_model(loop.strategy, GP_NODE).likelihood
    if noise == NoiseModel.measured:
        assert isinstance(likelihood, FixedNoiseGaussianLikelihood)
        variances = sorted(float(v) for v in likelihood.noise[:3])  # the three runs of the baseline
        assert [v / variances[0] for v in variances] == pytest.approx([1.0, 4.0, 16.0], rel=1e-3)
    else:
        assert type(likelihood) is GaussianLikelihood and likelihood.noise.numel() == 1


def test_a_failed_gp_point_with_measured_noise_is_told_the_largest_standard_error_so_far(compose):
    """A GP point whose runs all failed has no standard error: with ``optimizer.noise=measured`` it is
    told the largest one measured (0.4 here), and the next GP trial fits on every point."""
    loop = loop_for(compose, "optimizer.noise=measured", "optimizer.seed_points=1")
    replicated_points(loop, sems=(0.1, 0.2, 0.4, 0.1))
    index, params, generator = loop.next_trial()
    loop.tell(index, PointSummary(params=params, reason="flipped: every run"), generator)
    assert completed(loop, index)
    index, params, generator = loop.next_trial()
    assert generator == "GP" and inside(loop, params)
    noise = fitted_model(loop.strategy, GP_NODE).likelihood.noise
    assert float(noise.max()) == pytest.approx(float(noise.min()) * 16.0, rel=1e-3)  # 0.4² : 0.1²
    assert int((noise == noise.max()).sum()) == 2  # the baseline's 0.4 run and the failed point


# The length-scale prior's log-normal (μ, σ) over the trot's 3 parameters, worked out by hand:
# BoTorch's median e^(√2 + ln(3)/2); the unit prior's mode e^(μ - σ²) = 1.
LENGTHSCALE_PRIORS = {
    LengthscalePrior.dimension_scaled: (2**0.5 + 0.5493061443340549, 3**0.5),
    LengthscalePrior.unit: (0.25, 0.5),
}


@pytest.mark.parametrize("lengthscale_prior", list(LengthscalePrior))
def test_each_kernel_prior_is_the_fitted_gps(compose, lengthscale_prior):
    """The GP fitted for the first GP trial carries the chosen length-scale prior and the signal
    variance's Gamma(2, rate) prior of ``optimizer.signal_variance_rate``."""
    assert set(LENGTHSCALE_PRIORS) == set(LengthscalePrior)
    loop = loop_for(
        compose,
        f"optimizer.lengthscale_prior={lengthscale_prior}",
        "optimizer.signal_variance_rate=1.5",
        "optimizer.seed_points=1",
    )
    replicated_points(loop)
    index, params, generator = loop.next_trial()
    assert generator == "GP" and inside(loop, params)
    kernel = fitted_model(loop.strategy, GP_NODE).covar_module
    loc, scale = LENGTHSCALE_PRIORS[lengthscale_prior]
    lengthscale = kernel.base_kernel.lengthscale_prior
    assert (float(lengthscale.loc), float(lengthscale.scale)) == pytest.approx((loc, scale))
    assert (float(kernel.outputscale_prior.concentration), float(kernel.outputscale_prior.rate)) == (2.0, 1.5)


# The generators of 3 trials after the baseline with K_S = 2: Sobol then the GP, or no GP at all.
GENERATORS = {
    Strategy.bo: ["Sobol", "Sobol", "GP"],
    Strategy.sobol: ["Sobol", "Sobol", "Sobol"],
    Strategy.random: ["Random", "Random", "Random"],
}


def sobol_sequence(n: int, dims: int, seed: int) -> list[list[float]]:
    """The first ``n`` points of the scrambled Sobol sequence of ``seed`` in the unit cube (Ax's Sobol)."""
    return SobolEngine(dims, scramble=True, seed=seed).draw(n).double().tolist()


@pytest.mark.parametrize("strategy", list(Strategy))
def test_each_strategy_generates_its_points_inside_the_box_in_order(compose, strategy):
    """``bo`` and ``sobol`` draw the run's Sobol sequence (of ``seed``); ``random`` uniform points, not those."""
    assert set(GENERATORS) == set(Strategy)
    loop = loop_for(
        compose,
        f"optimizer.strategy={strategy}",
        "optimizer.seed_points=2",
        "optimizer.max_evaluations=3",
        "seed=3",
    )
    assert (GP_NODE in loop.strategy.nodes_by_name) == (strategy == Strategy.bo)
    loop.attach_baseline(PointSummary(params=BASELINE, mean_speed_cm_s=speed(BASELINE)))
    generators, unit = [], []
    for _ in range(3):
        index, params, generator = loop.next_trial()
        assert inside(loop, params), params
        loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params)), generator)
        assert completed(loop, index)
        generators.append(generator)
        unit.append([(params[n] - lo) / (hi - lo) for n, (lo, hi) in loop.space.items()])
    assert generators == GENERATORS[strategy]
    sobol = [i for i, g in enumerate(generators) if g == "Sobol"]
    expected = sobol_sequence(3, len(loop.space), seed=3)
    assert [unit[i] for i in sobol] == [pytest.approx(expected[i], abs=1e-4) for i in sobol]
    if strategy == Strategy.random:
        assert all(u != pytest.approx(e, abs=1e-3) for u, e in zip(unit, expected, strict=True))
        assert len({tuple(u) for u in unit}) == 3


TRANSFER_MODELS = {Transfer.prior_mean: PriorGP, Transfer.mtgp: TaskGP}


@pytest.mark.parametrize("transfer", list(Transfer))
def test_each_transfer_model_carries_the_prior_into_the_gp(compose, transfer):
    """A prior of the robot's own landscape (64 Sobol points of the bowl, 2 cm/s faster throughout):
    the first GP trial is chosen by the model ``optimizer.transfer`` names, which gives the prior
    a weight near 1, and goes near the bowl's centre. Three robot points before it: with two, the
    multi-task GP's leave-one-out predictions lose to the cold GP's (docs/transfer.md)."""
    assert set(TRANSFER_MODELS) == set(Transfer)
    box = compose().gait.search_space
    x = [
        [lo + u * (hi - lo) for u, (lo, hi) in zip(unit, box.values(), strict=True)]
        for unit in sobol_sequence(64, 3, 1)
    ]
    prior = PriorPoints((), tuple(map(tuple, x)), tuple(speed(dict(zip(box, p, strict=True))) + 2.0 for p in x))
    overrides = f"optimizer.transfer={transfer}", "optimizer.prior=synthetic", "optimizer.prior_seed_points=2"
    loop = AxLoop.of(compose(*overrides), prior)
    (spec,) = loop.strategy.nodes_by_name[GP_NODE].generator_specs
    spec.generator_gen_kwargs = CHEAP_ACQUISITION_SEARCH
    loop.attach_baseline(PointSummary(params=BASELINE, mean_speed_cm_s=speed(BASELINE)))
    for expected in ("Sobol", "Sobol", "GP"):
        index, params, generator = loop.next_trial()
        loop.tell(index, PointSummary(params=params, mean_speed_cm_s=speed(params)), generator)
        assert generator == expected
    assert type(fitted_model(loop.strategy, GP_NODE)) is TRANSFER_MODELS[transfer]
    assert loop.prior_weight() > 0.5
    assert speed(params) > 5.0, params  # of the bowl's 6 at its centre; its edges are at 2


def test_the_five_parameter_preset_draws_its_points_in_its_own_box(compose):
    loop = loop_for(compose, "experiment=gait5d", "optimizer.strategy=sobol", "optimizer.seed_points=2")
    assert loop.space == {
        "A_K": (15.0, 30.0),
        "A_B": (15.0, 30.0),
        "T": (3.0, 6.0),
        "body_phase": (-0.5, 0.5),
        "phase_lag": (-0.3, 0.3),
    }
    index, params, _ = loop.next_trial()
    assert inside(loop, params)
