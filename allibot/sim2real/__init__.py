"""Sim-to-real: measured speeds in (``measurements``), a simulator fitted to them out (``calibration``)."""

from allibot.core.logs import silence_import_banners

silence_import_banners()  # before any module of this package imports Ax
