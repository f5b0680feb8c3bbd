"""Bayesian optimization of the gait on Ax's ``Client`` API (imported lazily: Ax takes seconds)."""

from allibot.logs import silence_import_banners

silence_import_banners()  # before any module of this package imports Ax
