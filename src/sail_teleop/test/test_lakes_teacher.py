"""The teacher's check of generated lakes: a kept lake is one the scripted teacher sails cleanly, the same for the
same seed; refused draws are recorded and skipped, and a seed with no sailable draw is an error naming why."""

import pytest
from sail_sim.core import LakeConfig, WorldConfig, draw_lake
from sail_teleop.core import SailableLake, UnsailableLakeError, sailable_lake
from sail_teleop.core.lakes import MAX_FRAMES_PER_ROUND, ROUNDS_PER_START, teacher_check

# Small lakes with targets and starts close to the shore: the teacher refuses many of them. Lake seeds
# 1000-1019 are the evaluation's: never drawn here.
TIGHT = LakeConfig(across_min_m=90.0, across_max_m=110.0, width_min_m=50.0, aspect_min=0.4, target_clearance_m=4.0,
                   start_clearance_m=4.0, target_spacing_m=40.0, start_target_clearance_m=3.0)


def test_a_kept_lake_is_sailed_cleanly_and_the_same_for_the_same_seed():
    lake = sailable_lake(3)
    assert isinstance(lake, SailableLake)
    assert lake.seed == 3 and lake.clean_fraction >= 0.95
    assert lake.course == draw_lake(3, lake.attempt)
    assert [a for a, _ in lake.rejected] == list(range(lake.attempt))
    assert lake.to_dict() == lake.course.to_dict()
    again = sailable_lake(3)
    assert again.course == lake.course and again.attempt == lake.attempt
    assert again.clean_fraction == lake.clean_fraction and again.rejected == lake.rejected


def test_the_check_sails_every_round_from_varied_starts():
    course, world = draw_lake(3), WorldConfig()
    check = teacher_check(course, world, (3, 0))
    assert check.rounds == 20 and check.completed == 20 and check.reason == ""
    assert check.clean_fraction == check.clean / 20 >= 0.95
    assert teacher_check(course, world, (3, 0)) == check


def test_refused_draws_are_recorded_and_skipped():
    lakes = [sailable_lake(seed, lake_config=TIGHT, max_attempts=12) for seed in range(4)]
    refused = [lake for lake in lakes if lake.rejected]
    assert refused and any(not lake.rejected for lake in lakes)
    for lake in refused:
        assert [a for a, _ in lake.rejected] == list(range(lake.attempt))
        assert lake.course == draw_lake(lake.seed, lake.attempt, TIGHT)
        for attempt, reason in lake.rejected:
            course = draw_lake(lake.seed, attempt, TIGHT)
            assert course != lake.course
            check = teacher_check(course, WorldConfig(seed=lake.seed), (lake.seed, attempt))
            assert check.reason == reason and ("touched the shore" in reason or "completed in" in reason)


def test_a_seed_without_a_sailable_draw_raises_listing_every_attempt():
    with pytest.raises(UnsailableLakeError, match=r"lake seed 7: the teacher sailed none of 3 draws cleanly "
                                                  r"\(attempt 0: a clean fraction of 1.01 needs more clean rounds "
                                                  r"than the 20 sailed; attempt 1: .*; attempt 2: "):
        sailable_lake(7, clean_fraction=1.01, max_attempts=3)


def test_the_world_given_is_the_one_sailed():
    """In a calm the teacher completes no round in time: every draw is refused for that."""
    calm = WorldConfig(true_wind_speed_mps=0.2)
    frames = ROUNDS_PER_START * MAX_FRAMES_PER_ROUND
    with pytest.raises(UnsailableLakeError, match=f"attempt 0: start 0: 0 of 2 rounds completed in {frames} frames; "
                                                  f"attempt 1: start 0: 0 of 2 rounds completed"):
        sailable_lake(11, world_config=calm, max_attempts=2)


def test_bad_arguments_are_refused():
    with pytest.raises(ValueError, match="rounds"):
        sailable_lake(1, rounds=0)
