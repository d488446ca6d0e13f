"""The benchmarks' bookkeeping (their speeds are measured by `reposelab bench`, never asserted)."""
import numpy as np
import pytest

from dem.bench import bench_flat

R = 0.75e-3


def test_bench_flat_times_each_size_in_every_round_and_reports_costs_against_the_smallest(longgu31):
    out = bench_flat(longgu31, [400, 100], threads=1, radius_m=R, rounds=3, chunk_particle_steps=20000,
                     settle_steps=20)
    assert out.sizes == [100, 400] and out.rounds == 3 and out.threads == 1
    small, large = out.per_size
    assert (small["steps_per_chunk"], large["steps_per_chunk"]) == (200, 50)
    costs = np.array([small["cost_s_per_particle_step"], large["cost_s_per_particle_step"]])
    assert costs.shape == (2, 3) and np.all(costs > 0)
    # each ratio is of two chunks of the same round, then the median over the rounds
    assert small["cost_ratio_median"] == 1.0 and small["cost_ratio_quartiles"] == [1.0, 1.0]
    assert large["cost_ratio_median"] == pytest.approx(np.median(costs[1] / costs[0]), rel=1e-12)
    assert out.largest_over_smallest == large["cost_ratio_median"]
    assert large["particle_steps_per_s_best"] == pytest.approx(1.0 / costs[1].min(), rel=1e-12)
    assert large["contacts_per_particle"] > 3  # a settled dense pile, not a gas
