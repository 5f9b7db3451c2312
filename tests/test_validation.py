"""The physics against the paper's Fig. 11 (issue: make the patterns right).

Slow and not in the default suite: ``pytest -m slow``. It is the acceptance
test of the open validation work and FAILS with the current readings (see
docs/validation.md): Lambda is 1.4x theory at phi = 0.3.
"""

import numpy as np
import pytest

from frictional_fingers import Config, simulate
from frictional_fingers.sweep import run_seed


@pytest.mark.slow
@pytest.mark.parametrize("phi", [0.1, 0.3, 0.5])
def test_lambda_within_20_percent_of_theory(phi):
    """Mean Lambda over 2 seeds on 100 x 100 mm within 20 % of 2 sqrt(A) chi(phi),
    the band the paper's simulations meet (its Fig. 11)."""
    lams, theory = [], None
    for k in range(2):
        result = simulate(Config.build(phi=phi, seed=run_seed(0, k)))
        lams.append(result.summary["lambda_mm"])
        theory = result.summary["lambda_theory_mm"]
    assert abs(np.mean(lams) / theory - 1) < 0.20, (lams, theory)
