"""Two parts of the interface that meet do not cross."""

from frictional_fingers import Config, Simulation
from frictional_fingers.analysis import self_crossings


def test_a_move_into_a_front_that_met_another_is_refused():
    """At phi = 0.06 the fronts are thin: in this 70 mm cell two fingers meet
    near the right wall at step ~66,700 with less than 0.02 mm of front
    between them, and a move of 0.04 mm would carry one interface across the
    other (found by `benchmarks/soak.py`; up to 0.4.1 the run ended with the
    chain crossing itself). The move's swept area would cover air that is
    there already, so it is refused and its node stagnates."""
    sim = Simulation(
        Config.build(
            phi=0.0609, seed=124033353, **{"domain.width_mm": 70.0, "domain.height_mm": 70.0}
        )
    )
    sim.step(66_600)
    crossed = []
    while sim.stop_reason == "running":
        sim.step(50)
        if self_crossings(sim.chain_xy, closed=True):
            crossed.append(int(sim.summary()["steps"]))
    assert crossed == []  # 0.4.1: from step 66,742 to the end
    assert sim.stop_reason == "edge"  # it goes on to the wall, as before
