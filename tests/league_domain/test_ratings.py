"""Ratings on constructed matrices: OpenSkill leaderboards per role and Nash averaging."""

import numpy as np
import pytest
from arboids.league.domain.cells import least_played_first, success_matrix
from arboids.league.domain.ratings import leaderboards, nash_averaging

DEFENDERS = ["d-strong", "d-mid", "d-weak"]
ATTACKERS = ["a-strong", "a-mid", "a-weak"]
# Defender success rates: rows defenders, columns attackers. d-strong dominates every row,
# a-strong (lowest column everywhere) beats every defender most.
MATRIX = np.array([[0.60, 0.85, 0.95],
                   [0.30, 0.55, 0.80],
                   [0.10, 0.35, 0.60]])


def cells_of(matrix, defenders, attackers, episodes=100):
    return [{"defender_id": d, "attacker_id": a, "episodes": episodes,
             "successes": int(round(matrix[i, j] * episodes))}
            for i, d in enumerate(defenders) for j, a in enumerate(attackers)]


def test_leaderboards_order_members_in_each_role():
    boards = leaderboards(cells_of(MATRIX, DEFENDERS, ATTACKERS))
    assert [r.member_id for r in boards["defender"]] == DEFENDERS
    assert [r.member_id for r in boards["attacker"]] == ATTACKERS
    top = boards["defender"][0]
    assert top.role == "defender" and top.matches == 300 and top.wins == 60 + 85 + 95
    assert top.ordinal == pytest.approx(top.mu - 3 * top.sigma)
    assert boards["attacker"][0].wins == 300 - (60 + 30 + 10)
    assert all(0 < r.sigma < 25 / 3 for rows in boards.values() for r in rows)  # uncertainty shrank


def test_leaderboards_do_not_depend_on_input_order_or_splitting():
    cells = cells_of(MATRIX, DEFENDERS, ATTACKERS)
    reference = leaderboards(cells)
    assert leaderboards(cells[::-1]) == reference
    rounds = cells_of(MATRIX, DEFENDERS, ATTACKERS, episodes=50)
    # Two rounds of 50 episodes rate like one of 100 with the same counts.
    doubled = [{**c, "episodes": 100, "successes": 2 * c["successes"]} for c in rounds]
    assert leaderboards(rounds + rounds) == leaderboards(doubled)


def test_leaderboards_keep_roles_apart():
    # The same id in both roles (a symmetric test fixture) gets two independent ratings.
    boards = leaderboards([{"defender_id": "x", "attacker_id": "x", "episodes": 10,
                            "successes": 9}])
    assert boards["defender"][0].mu > 25 > boards["attacker"][0].mu


def test_leaderboards_reject_bad_cells():
    with pytest.raises(ValueError, match="successes"):
        leaderboards([{"defender_id": "d", "attacker_id": "a", "episodes": 5}])
    with pytest.raises(ValueError, match="12 of 10"):
        leaderboards([{"defender_id": "d", "attacker_id": "a", "episodes": 10, "successes": 12}])


def test_nash_dominant_defender_and_attacker_take_all_the_mass():
    nash = nash_averaging(MATRIX, DEFENDERS, ATTACKERS)
    assert nash.defender_mixture["d-strong"] == pytest.approx(1.0, abs=1e-6)
    assert nash.attacker_mixture["a-strong"] == pytest.approx(1.0, abs=1e-6)
    assert nash.value == pytest.approx(0.60)
    assert [m for m, _ in nash.ranked("defender")] == DEFENDERS
    assert [m for m, _ in nash.ranked("attacker")] == ATTACKERS
    assert nash.defender_scores["d-mid"] == pytest.approx(0.30, abs=1e-6)
    assert nash.attacker_scores["a-weak"] == pytest.approx(1 - 0.95, abs=1e-6)


def test_nash_rock_paper_scissors_gives_uniform_mixtures():
    rps = np.array([[0.5, 1.0, 0.0],
                    [0.0, 0.5, 1.0],
                    [1.0, 0.0, 0.5]])
    nash = nash_averaging(rps, DEFENDERS, ATTACKERS)
    for mixture in (nash.defender_mixture, nash.attacker_mixture):
        assert list(mixture.values()) == pytest.approx([1 / 3] * 3, abs=1e-6)
    assert nash.value == pytest.approx(0.5)


def test_nash_averaging_splits_mass_between_copies():
    # Maximum entropy: a duplicated defender shares its equilibrium mass with its copy.
    rps = np.array([[0.5, 1.0, 0.0], [0.5, 1.0, 0.0], [0.0, 0.5, 1.0], [1.0, 0.0, 0.5]])
    nash = nash_averaging(rps, ["r", "r-copy", "p", "s"], ATTACKERS)
    assert list(nash.defender_mixture.values()) == pytest.approx([1 / 6, 1 / 6, 1 / 3, 1 / 3],
                                                                 abs=1e-5)


def test_nash_averaging_rejects_bad_matrices():
    with pytest.raises(ValueError, match=r"\(2, 2\)"):
        nash_averaging(np.ones((2, 3)), ["a", "b"], ["x", "y"])
    with pytest.raises(ValueError, match=r"\('b', 'y'\)"):
        nash_averaging([[0.5, 0.5], [0.5, np.nan]], ["a", "b"], ["x", "y"])
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        nash_averaging([[1.5]], ["a"], ["x"])
    with pytest.raises(ValueError, match="repeat"):
        nash_averaging(np.ones((2, 1)), ["a", "a"], ["x"])


def test_success_matrix_from_cells_feeds_nash():
    cells = cells_of(MATRIX, DEFENDERS, ATTACKERS)
    matrix, d_ids, a_ids = success_matrix(cells, DEFENDERS, ATTACKERS)
    np.testing.assert_allclose(matrix, MATRIX)
    partial, _, _ = success_matrix(cells[:-1], DEFENDERS, ATTACKERS)
    assert np.isnan(partial[2, 2]) and not np.isnan(partial[:2]).any()


def test_least_played_first():
    existing = [{"defender_id": "d1", "attacker_id": "a1", "episodes": 200, "successes": 1},
                {"defender_id": "d1", "attacker_id": "a2", "episodes": 100, "successes": 1}]
    order = least_played_first(existing, ["d1", "d2"], ["a1", "a2"])
    assert order == [("d2", "a1"), ("d2", "a2"), ("d1", "a2"), ("d1", "a1")]
    with pytest.raises(ValueError, match="repeat"):
        least_played_first([], ["d1", "d1"], ["a1"])


def test_the_nash_subset_drops_the_member_with_most_unplayed_cells_first():
    from arboids.league.domain.ratings import complete_subset

    played = {("d1", "a1"), ("d1", "a2"), ("d2", "a1"), ("d2", "a2"), ("d3", "a1")}
    defenders, attackers, dropped = complete_subset(
        ["d1", "d2", "d3"], ["a1", "a2"], lambda d, a: (d, a) in played)
    assert (defenders, attackers, dropped) == (["d1", "d2"], ["a1", "a2"], ["d3"])


def test_the_nash_subset_is_empty_when_no_cell_is_played():
    from arboids.league.domain.ratings import complete_subset

    assert complete_subset(["d"], ["a"], lambda d, a: False) == ([], [], ["d", "a"])
