"""EI-plus: the over-exploitation rule fires when it should and not otherwise."""

from __future__ import annotations

import logging
import math

import pytest
import torch
from ax.generators.torch.botorch_modular.kernels import ScaleMaternKernel
from botorch.models import SingleTaskGP

from allibot.optim.ei_plus import over_exploiting, posterior_and_noise_std, with_inflated_signal_variance

torch.manual_seed(0)


def gp(noise: float) -> SingleTaskGP:
    # Six replicates at 0.8: the posterior σ there falls to about σ_noise / √6 < 0.5 σ_noise.
    x = torch.tensor([[0.1], [0.2], [0.3]] + [[0.8]] * 6, dtype=torch.float64)
    y = torch.sin(6 * x)
    model = SingleTaskGP(
        x, y, train_Yvar=torch.full_like(y, noise**2), covar_module=ScaleMaternKernel(ard_num_dims=1)
    )
    model.covar_module.base_kernel.lengthscale = 0.3
    model.covar_module.outputscale = 1.0
    model.eval()
    return model


def matern52(a: torch.Tensor, b: torch.Tensor, lengthscale: float) -> torch.Tensor:
    r = math.sqrt(5) * torch.cdist(a, b) / lengthscale
    return (1 + r + r**2 / 3) * torch.exp(-r)


def test_posterior_and_noise_std_equal_a_gp_posterior_computed_by_hand():
    # gp(): Matérn 5/2, length 0.3, signal variance 1, fixed noise σ = 0.5, on Standardize's scale.
    model = gp(noise=0.5)
    x_train = model.train_inputs[0]
    y = torch.sin(6 * x_train)
    std = y.std()  # Standardize's (unbiased); its noise there is (0.5 / std)²
    x = torch.tensor([[0.8], [0.55], [0.2]], dtype=torch.float64)
    k = matern52(x_train, x_train, 0.3) + (0.5 / std) ** 2 * torch.eye(len(x_train), dtype=torch.float64)
    k_star = matern52(x_train, x, 0.3)
    latent_variance = 1.0 - (k_star * torch.linalg.solve(k, k_star)).sum(0)
    sigma_q, sigma_noise = posterior_and_noise_std(model, x)
    assert torch.allclose(sigma_q, std * latent_variance.sqrt(), rtol=1e-6)
    assert torch.allclose(sigma_noise, torch.full((3,), 0.5, dtype=torch.float64), rtol=1e-6)  # the known noise


def test_the_noise_std_of_a_fitted_gp_is_the_noise_in_the_data():
    from botorch.fit import fit_gpytorch_mll
    from gpytorch.mlls import ExactMarginalLogLikelihood

    sigma = 0.2
    generator = torch.Generator().manual_seed(0)
    x = torch.rand(60, 1, generator=generator, dtype=torch.float64)
    y = torch.sin(6 * x) + sigma * torch.randn(60, 1, generator=generator, dtype=torch.float64)
    model = SingleTaskGP(x, y)  # noise inferred
    fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
    model.eval()
    sigma_q, sigma_noise = posterior_and_noise_std(model, torch.tensor([[0.3], [0.7]], dtype=torch.float64))
    assert torch.allclose(sigma_noise, torch.full((2,), sigma, dtype=torch.float64), rtol=0.25)
    assert torch.all(sigma_q < 0.5 * sigma)  # 60 points: the latent function is known far better than one sample


def test_fires_at_a_heavily_sampled_point_with_noise():
    model = gp(noise=0.5)
    at_replicates = torch.tensor([[0.8]], dtype=torch.float64)
    sigma_q, sigma_noise = posterior_and_noise_std(model, at_replicates)
    assert sigma_q < 0.5 * sigma_noise
    assert over_exploiting(model, at_replicates, 0.5)


def test_does_not_fire_away_from_the_data_or_at_a_lightly_sampled_point():
    model = gp(noise=0.5)
    assert not over_exploiting(model, torch.tensor([[0.55]], dtype=torch.float64), 0.5)
    assert not over_exploiting(model, torch.tensor([[0.2]], dtype=torch.float64), 0.5)  # sampled once
    quiet = gp(noise=1e-4)  # K_D = true: only a point already sampled can be over-exploited
    assert not over_exploiting(quiet, torch.tensor([[0.55]], dtype=torch.float64), 0.5)


def test_threshold_is_the_exploration_ratio():
    model = gp(noise=0.5)
    x = torch.tensor([[0.8]], dtype=torch.float64)
    sigma_q, sigma_noise = posterior_and_noise_std(model, x)
    ratio = float(sigma_q / sigma_noise)
    assert over_exploiting(model, x, ratio * 1.01) and not over_exploiting(model, x, ratio * 0.99)


def test_inflating_the_signal_variance_raises_posterior_variance_between_observations():
    model = gp(noise=0.5)
    x = torch.linspace(0, 1, 21, dtype=torch.float64).unsqueeze(-1)
    before, _ = posterior_and_noise_std(model, x)
    inflated = with_inflated_signal_variance(model, 10.0)
    after, _ = posterior_and_noise_std(inflated, x)
    assert torch.all(after > before)
    assert model.covar_module.outputscale.item() == pytest.approx(1.0)  # the fitted model is untouched


def test_rule_fires_inside_an_ax_run_that_keeps_sampling_one_corner(caplog):
    from ax.api.client import Client
    from ax.api.configs import RangeParameterConfig

    from allibot.optim.ax_loop import quiet_ax
    from allibot.optim.strategy import build_strategy

    quiet_ax()
    client = Client(random_seed=0)
    client.configure_experiment(
        parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in ("a", "b")]
    )
    client.configure_optimization(objective="f")
    client.set_generation_strategy(build_strategy("bo", "ei_plus", 3, 2, 0, 0.5))
    caplog.set_level(logging.INFO, logger="allibot.optim.ei_plus")
    for _ in range(11):  # a linear objective: plain EI returns to the best corner again and again
        ((index, p),) = client.get_next_trials(max_trials=1).items()
        client.complete_trial(trial_index=index, raw_data={"f": (p["a"] + p["b"], 0.05)})
    assert "over-exploiting point re-chosen" in caplog.text


def test_the_inflation_schedule_is_n_then_ten_times_more_five_times_at_most():
    from allibot.optim.ei_plus import inflation_factors

    assert inflation_factors(7) == [7.0, 70.0, 700.0, 7000.0, 70000.0]


def test_the_incumbent_is_the_best_posterior_mean_at_the_sampled_points():
    from allibot.optim.ei_plus import best_posterior_mean

    model = gp(noise=0.5)
    x = model.train_inputs[0]
    with torch.no_grad():
        means = model.posterior(x).mean.squeeze(-1)
    assert best_posterior_mean(model, x) == pytest.approx(float(means.max()))
    assert best_posterior_mean(model, x) < float(model.train_targets.max())  # shrunk below the luckiest sample


def test_a_re_choice_moves_off_the_over_exploited_point_and_is_counted(caplog):
    """A linear objective with noise keeps EI at one corner; EI-plus's retries must leave it."""
    from ax.api.client import Client
    from ax.api.configs import RangeParameterConfig

    from allibot.optim.ax_loop import quiet_ax
    from allibot.optim.ei_plus import ExpectedImprovementPlus, inflation_factors
    from allibot.optim.strategy import build_strategy

    quiet_ax()
    fired: list[tuple[int, list[float]]] = []
    optimize = ExpectedImprovementPlus.optimize

    def spy(self, *args, **kwargs):
        out = optimize(self, *args, **kwargs)
        moved = [float((out[0] - r).abs().max()) for r in self.rejected]
        fired.append((self.retries, list(self.factors), int(self.X_observed.shape[0]), moved))
        return out

    ExpectedImprovementPlus.optimize = spy
    try:
        client = Client(random_seed=0)
        client.configure_experiment(
            parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in "ab"]
        )
        client.configure_optimization(objective="f")
        client.set_generation_strategy(build_strategy("bo", "ei_plus", 3, 2, 0, 0.5))
        caplog.set_level(logging.INFO, logger="allibot.optim.ei_plus")
        for _ in range(12):
            ((index, p),) = client.get_next_trials(max_trials=1).items()
            client.complete_trial(trial_index=index, raw_data={"f": p["a"] + p["b"] + 0.05 * (index % 3 - 1)})
    finally:
        ExpectedImprovementPlus.optimize = optimize
    retried = [entry for entry in fired if entry[0]]
    assert retried, "the rule never fired"
    for retries, factors, n, moved in retried:
        assert factors == inflation_factors(n)[:retries] and retries <= 5
        if retries < 5:  # accepted because it no longer over-exploits: away from the first, rejected choice
            assert moved[0] > 1e-3, moved
    assert f"re-chosen {retried[0][0]} time(s)" in caplog.text


def test_the_timing_gp_predicts_seconds_from_the_log_of_the_measured_costs():
    from allibot.optim.ei_plus import cost_model

    a, b = torch.linspace(0, 1, 9, dtype=torch.float64), torch.tensor([0.0, 0.5, 1.0] * 3, dtype=torch.float64)
    costs = [
        [float(x), float(y), math.exp(2 * float(x))] for x, y in zip(a, b, strict=True)
    ]  # e^(2a) s, b plays no part
    model = cost_model(costs, torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64))
    with torch.no_grad():
        log_seconds = model.posterior(torch.tensor([[0.5, 0.5], [0.9, 0.1]], dtype=torch.float64)).mean
    assert math.exp(float(log_seconds[0])) == pytest.approx(math.e, rel=0.1)
    assert math.exp(float(log_seconds[1])) == pytest.approx(math.exp(1.8), rel=0.1)


def test_ei_per_second_plus_goes_where_evaluations_are_cheap():
    """The objective ignores ``a``; a trial costs e^(4a) seconds. EI alone is indifferent to
    ``a``; EI per second must keep to its cheap end (a divided-by-cost rule, not multiplied)."""
    from ax.api.client import Client
    from ax.api.configs import RangeParameterConfig

    from allibot.optim.ax_loop import quiet_ax
    from allibot.optim.ax_private import set_acquisition_options
    from allibot.optim.strategy import GP_NODE, build_strategy

    quiet_ax()
    client = Client(random_seed=0)
    client.configure_experiment(
        parameters=[RangeParameterConfig(name=n, parameter_type="float", bounds=(0.0, 1.0)) for n in "ab"]
    )
    client.configure_optimization(objective="f")
    strategy = build_strategy("bo", "ei_per_second_plus", 3, 2, 0, 0.5)
    client.set_generation_strategy(strategy)
    costs: list[list[float]] = []
    gp_a = []
    for _ in range(8):
        set_acquisition_options(strategy, GP_NODE, costs=list(costs))
        ((index, p),) = client.get_next_trials(max_trials=1).items()
        if strategy.current_node_name == GP_NODE:
            gp_a.append(p["a"])
        client.complete_trial(trial_index=index, raw_data={"f": math.sin(3 * p["b"])})
        costs.append([p["a"], p["b"], math.exp(4 * p["a"])])
    assert len(gp_a) == 4 and max(gp_a) < 0.3, gp_a  # the Sobol points had a up to 0.95
