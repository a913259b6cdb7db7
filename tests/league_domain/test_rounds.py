"""The next evaluation round: least-played round first, the cells level, the rounds left."""

import pytest
from arboids.league.domain.rounds import next_round


def test_the_least_played_round_goes_first_and_counts_what_is_left():
    played = {"a": (8, 2), "b": (4, 1), "c": (0, 0), "d": (12, 3)}
    upcoming = next_round(played, target=12, episodes_per_round=4)
    assert upcoming.index == 0 and upcoming.cells == ["c"]
    assert upcoming.remaining == 1 + 2 + 3  # a, b, c; d is full


def test_cells_at_the_same_round_play_together_in_the_given_order():
    upcoming = next_round({"x": (4, 1), "y": (0, 0), "z": (0, 0)}, 8, 4)
    assert (upcoming.index, upcoming.cells) == (0, ["y", "z"])


def test_a_partial_round_still_needs_a_whole_round():
    assert next_round({"a": (5, 1)}, 8, 4).remaining == 1


def test_nothing_to_play_once_every_cell_reaches_the_target():
    assert next_round({"a": (8, 2), "b": (9, 3)}, 8, 4) is None
    assert next_round({}, 8, 4) is None


def test_a_target_below_one_is_refused():
    with pytest.raises(ValueError, match=">= 1"):
        next_round({"a": (0, 0)}, 0, 4)
