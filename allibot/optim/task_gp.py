"""The GP that learns how far the prior speaks for the robot: a multi-task GP over (gait, source).

    f(x, t) ~ GP(0, k(x, x') · B[t, t'])    t = 0: the prior's points, t = 1: this robot's

The prior's points (``optimizer.prior``) and the robot's own go into one GP (an intrinsic
coregionalization model: BoTorch's ``MultiTaskGP``, Swersky, Snoek & Adams 2013; the Ax
team's sim-plus-real policy search, Letham & Bakshy 2019). The kernel ``k`` is the cold
start's (ARD Matérn 5/2, its priors); the 2 × 2 task covariance ``B`` is fitted with it by
marginal likelihood at every GP trial, so the correlation between the two sources is
learned from the data: where the robot disagrees with the prior it falls, and the robot's
own points rule. Each source's speeds are standardized on their own (its mean and spread),
so a prior that is faster or slower throughout costs nothing. The acquisition sees the
robot's task only.

Against ``prior_gp`` (the prior as a fixed mean): that carries the prior's landscape, not
its points, so its fits cost what a cold start's cost; this one carries the prior's points
in every kernel matrix. docs/transfer.md compares the two.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch
from botorch.models.model import Model
from botorch.models.multitask import MultiTaskGP
from botorch.models.transforms.input import Normalize
from botorch.utils.datasets import SupervisedDataset
from botorch.utils.types import DEFAULT

PRIOR_TASK, ROBOT_TASK = 0, 1


class TaskGP(MultiTaskGP):
    """``MultiTaskGP`` over this run's points (task 1) and the prior's (task 0); Ax builds it
    from the options ``prior_x``, ``prior_y`` (the prior's points, parameters in the search
    space's units) and ``bounds`` ([low, high] rows), and sees a single-task model: its
    inputs, posterior and outcome are the robot's. Inputs are normalized by ``bounds``
    (Ax's ``input_transform`` is replaced: it knows nothing of the task column); the
    robot's outcomes are used as Ax gives them, standardized, and ``outcome_transform``
    is not used. No ``task_feature`` argument: to Ax the search space has no task
    parameter, and the prior's points are never trials."""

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
        if train_Yvar is not None:
            raise ValueError("TaskGP fits its noise: it takes no train_Yvar")
        dims = train_X.shape[-1]
        x = torch.cat([torch.tensor(prior_x, dtype=train_X.dtype), train_X])
        task = torch.cat([torch.full((len(prior_x), 1), PRIOR_TASK), torch.full((len(train_X), 1), ROBOT_TASK)])
        prior_speeds = torch.tensor(prior_y, dtype=train_Y.dtype).unsqueeze(-1)
        # The prior's speeds z-scored on their own; the robot's come so from Ax (its Y transform).
        prior_speeds = (prior_speeds - prior_speeds.mean()) / prior_speeds.std().nan_to_num(1.0).clamp_min(1e-9)
        y = torch.cat([prior_speeds, train_Y])
        super().__init__(
            torch.cat([x, task.to(x)], dim=-1),
            y,
            task_feature=dims,
            covar_module=covar_module,
            likelihood=likelihood,
            output_tasks=[ROBOT_TASK],
            all_tasks=[PRIOR_TASK, ROBOT_TASK],
            outcome_transform=None,
            # Ax's Normalize knows the gait's columns only: the search space's box, the task left as it is.
            input_transform=Normalize(
                dims + 1, indices=list(range(dims)), bounds=torch.tensor(bounds, dtype=train_X.dtype)
            ),
        )

    @classmethod
    def construct_inputs(cls, training_data: SupervisedDataset, **options) -> dict:
        return {"train_X": training_data.X, "train_Y": training_data.Y, **options}


def task_correlation(model: Model) -> float | None:
    """The fitted correlation between the prior's task and the robot's (None for any other model)."""
    if not isinstance(model, TaskGP):
        return None
    with torch.no_grad():
        b = model.covar_module.kernels[1].covar_matrix.to_dense()  # data kernel × task kernel
    return float(b[PRIOR_TASK, ROBOT_TASK] / (b[PRIOR_TASK, PRIOR_TASK] * b[ROBOT_TASK, ROBOT_TASK]).sqrt())
