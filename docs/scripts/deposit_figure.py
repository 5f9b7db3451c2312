"""docs/img/validation-deposit.png: beads to the link against beads to the wedge.

    python docs/scripts/deposit_figure.py

phi = 0.1, 0.3, 0.5 with the first seed of a sweep, defaults otherwise.
"""

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from frictional_fingers import Config, Simulation  # noqa: E402
from frictional_fingers.plotting import plot_pattern  # noqa: E402
from frictional_fingers.sweep import run_seed  # noqa: E402

fig, axes = plt.subplots(2, 3, figsize=(12, 8.4))
for row, deposit in enumerate(("link", "wedge")):
    for col, phi in enumerate((0.1, 0.3, 0.5)):
        sim = Simulation(Config.build(phi=phi, seed=run_seed(0, 0),
                                      **{"numerics.deposit": deposit}))
        sim.run()
        plot_pattern(sim.concentration, sim.air_mask, sim.grid_mm, ax=axes[row, col],
                     title=f"deposit = {deposit}, phi = {phi}: Lambda {sim.lambda_mm:.2f} mm, "
                           f"{sim.stop_reason}")
fig.tight_layout()
fig.savefig("docs/img/validation-deposit.png", dpi=90)
