"""The one place allibot reaches into Ax internals, for what Ax 1.3 has no public API for.

EI-plus re-chooses a point with a modified GP: that needs the ``Acquisition``'s model
and a rebuilt BoTorch acquisition function on another model, which Ax keeps private.
``tests/test_ax_private.py`` checks every name used here and fails naming the installed
Ax version if an upgrade moves them.
"""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from typing import Any

from ax.generators.torch.botorch_modular.acquisition import Acquisition
from botorch.models.model import Model

TESTED_AX = "1.3"  # the Ax minor version these internals were read from


def acquisition_model(acquisition: Acquisition) -> Model:
    """The (subset) GP the acquisition function is built on."""
    return acquisition._model


@contextmanager
def acquisition_on(acquisition: Acquisition, model: Model, **acqf_options: Any) -> Iterator[None]:
    """Within the block, ``acquisition`` optimizes its acquisition function built on ``model``
    (with ``acqf_options`` added to the BoTorch options, e.g. ``best_f``).

    Both the model and the BoTorch acquisition function are restored afterwards, so a
    re-choice with an inflated kernel leaves nothing inflated behind."""
    saved_model, saved_acqf = acquisition._model, acquisition.acqf
    acqf_class, options = acquisition.botorch_acqf_classes_with_options[0]
    acquisition._model = model
    try:
        options = {**options, **acqf_options}
        acquisition.acqf = acquisition._construct_botorch_acquisition(acqf_class, options, model)
        yield
    finally:
        acquisition._model, acquisition.acqf = saved_model, saved_acqf
