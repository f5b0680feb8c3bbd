"""Where library output goes: progress lines and warnings on the terminal, the rest in the run's log.

Ax and MLflow attach their own terminal handlers at INFO ("SQL storage initialized",
"Creating initial MLflow database tables", every generation step). Here their loggers
hand their records to the root logger instead, which Hydra's job logging
(``conf/hydra/job_logging/allibot.yaml``) sends to ``<run dir>/allibot.log`` at INFO and
to the terminal from WARNING up.
"""

from __future__ import annotations

import logging

LIBRARIES = ("ax", "mlflow")
# Ax logs this at INFO while it is being imported, before any handler of ours can be set.
IMPORT_BANNERS = ("ax.storage.sqa_store.with_db_settings_base",)


def _dropped(record: logging.LogRecord) -> bool:
    return False


def silence_import_banners() -> None:
    """A filter, not ``disabled``: Hydra's job logging (``dictConfig`` with ``disable_existing_loggers:
    false``) enables every existing logger again, after this runs and before Ax is imported."""
    for name in IMPORT_BANNERS:
        logging.getLogger(name).addFilter(_dropped)


def adopt_library_loggers() -> None:
    """Send Ax's and MLflow's records through the root logger's handlers (call after importing them)."""
    for name in LIBRARIES:
        logger = logging.getLogger(name)
        logger.handlers.clear()
        logger.propagate = True
