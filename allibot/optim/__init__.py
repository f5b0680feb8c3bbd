"""Bayesian optimization of the gait on Ax's ``Client`` API (imported lazily: Ax takes seconds)."""

from allibot.core.logs import silence_import_banners

silence_import_banners()  # before any module of this package imports Ax
