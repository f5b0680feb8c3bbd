"""The normalised cycloidal transition of thesis 5.3, read as docs/design.md (3.3) fixes the misprints."""

from __future__ import annotations

import math


def cycloid(tau: float) -> float:
    """s(τ) = τ − sin(2πτ)/(2π): 0 → 1 over τ ∈ [0, 1] with zero velocity at both ends."""
    tau = min(max(tau, 0.0), 1.0)
    return tau - math.sin(2.0 * math.pi * tau) / (2.0 * math.pi)
