"""Every seed has one purpose: training, validation, test and recording seeds never meet."""

import pytest

from epg_lerobot.evaluation import eval_jobs
from epg_lerobot.seeds import MAX_RUN_SEED, RECORDING, TEST, TRAINING, VALIDATION, Purpose, held_out_seeds, training_seed

RANGES = [RECORDING, TEST, VALIDATION, TRAINING]


def test_the_ranges_are_disjoint_and_fit_a_31_bit_seed():
    for a in RANGES:
        assert 0 <= a.start < a.stop <= 2**31
        for b in RANGES:
            if a is not b:
                assert a.stop <= b.start or b.stop <= a.start, (a, b)


@pytest.mark.parametrize("run_seed", [0, 1, 7, MAX_RUN_SEED])
def test_validation_and_test_seeds_never_overlap(run_seed):
    validation = {s for seeds in held_out_seeds(VALIDATION, run_seed, 4, 1000) for s in seeds}
    test = {s for seeds in held_out_seeds(TEST, run_seed, 4, 1000) for s in seeds}
    assert all(s in VALIDATION for s in validation) and all(s in TEST for s in test)
    assert not validation & test
    assert len(validation) == len(test) == 4000  # no two scenarios share a seed


def test_training_seeds_stay_in_their_range_for_any_generation():
    seeds = [training_seed(r, g, p, k) for r in (0, 1, MAX_RUN_SEED) for g in (0, 1, 100, 10_000) for p in Purpose for k in range(4)]
    assert all(s in TRAINING for s in seeds)
    assert len(set(seeds)) == len(seeds)
    assert training_seed(3, 5, Purpose.ROLLOUT, 2) == training_seed(3, 5, Purpose.ROLLOUT, 2)


def test_seed_zero_test_seeds_are_the_readme_tables_seeds():
    assert [job.seed for job in eval_jobs([None], 3, 0)] == [10_000_000, 10_000_001, 10_000_002]


def test_out_of_range_requests_are_refused():
    with pytest.raises(ValueError, match="--seed"):
        training_seed(MAX_RUN_SEED + 1, 0, 0)
    with pytest.raises(ValueError, match="past the validation seed range"):
        held_out_seeds(VALIDATION, MAX_RUN_SEED, 10, 5)
    with pytest.raises(ValueError, match="test or validation"):
        held_out_seeds(TRAINING, 0, 1, 5)
