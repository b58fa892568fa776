"""Random inputs shared by the model tests (imported by them; not a test file)."""

from __future__ import annotations

import numpy as np

from robot.model import WMMParams


def random_params(rng: np.random.Generator) -> WMMParams:
    """A random, valid parameter set: every default scaled by a factor in [0.3, 3]."""
    base = WMMParams().as_dict()
    vals = {k: v * rng.uniform(0.3, 3.0) for k, v in base.items()}
    # exercise the degenerate-but-allowed geometry of a centred axle or a mount at C
    if rng.uniform() < 0.2:
        vals["d"] = 0.0
    if rng.uniform() < 0.2:
        vals["L_a"] = 0.0
    return WMMParams(**vals)
