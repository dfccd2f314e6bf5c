"""Kept sampling plans (hipwear.wear_sampling): the same cup-head map transfers bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from hipwear import get_preset
from hipwear.errors import InvalidParameterError
from hipwear.gait import rotation_matrix
from hipwear.grid import CupGrid
from hipwear.simulation import Simulation
from hipwear.wear import HeadGrid, cup_field_on_head, head_depth_on_cup
from hipwear.wear_params import RunSettings, WearLaw
from hipwear.wear_sampling import SamplingPlans


@pytest.mark.parametrize(("n", "beta_deg"), [(33, 45.0), (65, 45.0), (65, 0.0)])
def test_a_kept_plan_samples_as_the_direct_sampler_bit_for_bit(n: int, beta_deg: float) -> None:
    """Cup fields on the head (a contact patch, a field over the whole cup, zeros) and head fields
    on the cup, at random rotations and at the identity (nodes exactly on the rim), through a plan
    and directly: equal to the bit; a second call reuses the plan."""
    cup = CupGrid(n, np.radians(beta_deg), 0.014)
    head = HeadGrid.matching(cup)
    plans = SamplingPlans(cup, head)
    rng = np.random.default_rng(n)
    patch = np.zeros(cup.shape)
    i0, j0 = n // 2, n // 3
    patch[i0 - 4 : i0 + 5, j0 - 4 : j0 + 5] = rng.random((9, 9))
    whole = rng.random(cup.shape)
    head_field = rng.random(head.shape)
    for q in [np.eye(3)] + [rotation_matrix(rng.uniform(-0.6, 0.6, 3)) for _ in range(4)]:
        for field in (patch, whole, np.zeros(cup.shape)):
            np.testing.assert_array_equal(
                cup_field_on_head(field, q, cup, head, plans=plans), cup_field_on_head(field, q, cup, head)
            )
        on_cup = head_depth_on_cup(head_field, q, cup, head, plans=plans)
        np.testing.assert_array_equal(on_cup, head_depth_on_cup(head_field, q, cup, head))
    size = len(plans)
    assert size == 10 and plans.nbytes > 0
    cup_field_on_head(patch, np.eye(3), cup, head, plans=plans)
    assert len(plans) == size  # reused, not recomputed


def test_plans_beyond_the_budget_are_not_kept_and_the_maps_stay_the_same() -> None:
    cup = CupGrid(33, np.radians(45.0), 0.014)
    head = HeadGrid.matching(cup)
    none = SamplingPlans(cup, head, budget_mb=0.0)
    assert none.cup_plan(np.eye(3)) is None and none.head_plan(np.eye(3)) is None and len(none) == 0
    field = np.random.default_rng(1).random(cup.shape)
    on_head = cup_field_on_head(field, np.eye(3), cup, head, plans=none)
    np.testing.assert_array_equal(on_head, cup_field_on_head(field, np.eye(3), cup, head))
    with pytest.raises(InvalidParameterError, match="budget_mb"):
        SamplingPlans(cup, head, budget_mb=-1.0)


def test_a_wear_run_with_kept_plans_repeats_one_without(monkeypatch: pytest.MonkeyPatch) -> None:
    """Two updates of a 33-node, 10-step wear run: the same volumes, depths and maps to the bit
    with the simulation's plans as with none (every sampling direct)."""

    def run(budget: float) -> list:
        import hipwear.simulation as simulation

        monkeypatch.setattr(simulation, "SAMPLING_BUDGET_MB", budget)
        params = get_preset("head28")
        params.numerics.grid = 33
        sim = Simulation(params, WearLaw(update_interval=100_000), RunSettings(cycles=200_000, steps=10))
        history = sim.run()
        assert (len(sim._plans) > 0) == (budget > 0.0)
        return history

    kept, direct = run(160.0), run(0.0)
    for a, b in zip(kept, direct, strict=True):
        assert a.volume_cup_m3 == b.volume_cup_m3 and a.volume_head_m3 == b.volume_head_m3
        np.testing.assert_array_equal(a.wear_depth_cup, b.wear_depth_cup)
        np.testing.assert_array_equal(a.wear_depth_head, b.wear_depth_head)
