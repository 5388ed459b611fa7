"""The run's defaults that need no simulator: how many workers without --workers, and the progress bar's text."""

from ood_bench.run.runner import default_workers, format_duration, progress_text, usable_cores


def test_a_light_policy_gets_one_worker_a_core_but_no_more_than_there_are_episodes():
    assert default_workers(cores=2, pending=216, light_policy=True) == 2
    assert default_workers(cores=16, pending=5, light_policy=True) == 5
    assert default_workers(cores=8, pending=0, light_policy=True) == 1


def test_a_model_built_in_process_gets_one_worker():
    assert default_workers(cores=16, pending=216, light_policy=False) == 1


def test_usable_cores_is_at_least_one():
    assert usable_cores() >= 1


def test_durations():
    assert format_duration(7.4) == "0:07"
    assert format_duration(245) == "4:05"
    assert format_duration(3723) == "1:02:03"
    assert format_duration(-3) == "0:00"


def test_progress_text_gives_episodes_per_minute_and_time_left():
    # 10 episodes in 30 s: 20 per minute; 50 left take 2.5 minutes
    assert progress_text(9, 10, 10, 30.0, 50) == "success 9/10, 20.0 episodes/min, 2:30 left"
    # resumed: 100 already recorded, 4 run now in 60 s (4/min), 96 left: 24 minutes
    assert progress_text(101, 104, 4, 60.0, 96) == "success 101/104, 4.0 episodes/min, 24:00 left"


def test_progress_text_before_any_rate():
    assert progress_text(0, 0, 0, 0.0, 10) == "success 0/0"
