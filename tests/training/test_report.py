"""The results report: its curve summary and its argument checks."""

import pytest

from arboids.training.report import _named, summarize


def rows(*points):
    return [{"env_steps": 1000 * i, "wall_s": 60.0 * minutes, "success_rate": success}
            for i, (minutes, success) in enumerate(points)]


def test_summary_finds_peak_first_crossing_and_tail_mean():
    curve = rows((0, 0.5), (10, 0.85), (20, 0.6), (40, 0.9), (50, 0.7))
    m = summarize(curve, threshold=0.8, tail_minutes=15)
    assert (m["peak"], m["peak_steps"], m["peak_min"]) == (0.9, 3000, 40)
    assert (m["first_steps"], m["first_min"]) == (1000, 10)
    assert m["tail_mean"] == pytest.approx(0.8)  # the evaluations at 40 and 50 minutes
    assert (m["end_steps"], m["end_min"]) == (4000, 50)


def test_summary_of_a_curve_that_never_crosses():
    m = summarize(rows((0, 0.2), (5, 0.4)), threshold=0.8)
    assert m["first_min"] is None and m["first_steps"] is None


@pytest.mark.parametrize("item", ["ARBoids", "=runs/x", "ARBoids="])
def test_named_arguments_need_a_name_and_a_directory(item):
    with pytest.raises(SystemExit, match="NAME=DIR"):
        _named(item, "--run")
