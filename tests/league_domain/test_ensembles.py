"""Ensembles, the ensemble report and the overfitting report on constructed counts."""

import pytest
from arboids.league.domain.ensembles import (
    Ensemble,
    ensemble_report,
    overfitting_report,
    pool_mixture,
)

from arboids.stats import OutcomeCounts, wilson_interval


def counts(successes: int, episodes: int = 100) -> OutcomeCounts:
    return OutcomeCounts(episodes=episodes, breach=episodes - successes, collision=0,
                         capture=successes, passed=0, timeout=0)


def test_ensemble_normalises_weights():
    ensemble = Ensemble("mix-1", ("apf", "att-3"), (3, 1))
    assert ensemble.weights == (0.75, 0.25)
    assert Ensemble.from_weights("mix-1", {"apf": 2.0, "att-3": 2.0}).mixture() == {
        "apf": 0.5, "att-3": 0.5}


@pytest.mark.parametrize("name, members, weights, match", [
    ("Bad Name", ("apf",), (1.0,), "'Bad Name'"),
    ("", ("apf",), (1.0,), "''"),
    ("mix", (), (), "no members"),
    ("mix", ("apf", "b"), (1.0,), "2 members but 1 weights"),
    ("mix", ("apf", "apf"), (1.0, 1.0), "repeats"),
    ("mix", ("apf", "b"), (1.0, -0.5), r"\[-0.5\]"),
    ("mix", ("apf",), (float("nan"),), "nan"),
    ("mix", ("apf", "b"), (0.0, 0.0), "all be zero"),
])
def test_ensemble_rejects_bad_input(name, members, weights, match):
    with pytest.raises(ValueError, match=match):
        Ensemble(name, members, weights)


def test_ensemble_report_numbers():
    ensemble = Ensemble("mix", ("apf", "att-1", "att-2"), (0.5, 0.25, 0.25))
    results = {"apf": counts(80), "att-1": counts(60), "att-2": counts(30), "other": counts(0)}
    report = ensemble_report(results, ensemble)
    assert [m.member_id for m in report.members] == ["apf", "att-1", "att-2"]  # "other" ignored
    assert [m.success_rate for m in report.members] == [0.8, 0.6, 0.3]
    assert report.members[2].ci95 == wilson_interval(30, 100)
    assert report.mixture_success == pytest.approx(0.5 * 0.8 + 0.25 * 0.6 + 0.25 * 0.3)
    low, high = report.mixture_ci95
    assert low < report.mixture_success < high and high - low < 0.2
    assert report.worst_member.member_id == "att-2"
    # A plain mapping of weights works too.
    assert ensemble_report(results, {"apf": 1, "att-1": 1}).mixture_success == pytest.approx(0.7)


def test_ensemble_report_errors_name_the_member():
    ensemble = Ensemble("mix", ("apf", "att-1"), (1, 1))
    with pytest.raises(ValueError, match="att-1"):
        ensemble_report({"apf": counts(5)}, ensemble)
    with pytest.raises(ValueError, match="0 episodes"):
        ensemble_report({"apf": counts(5), "att-1": counts(0, episodes=0)}, ensemble)
    with pytest.raises(ValueError, match="successes <= episodes"):
        ensemble_report({"apf": {"episodes": 10, "successes": 11}, "att-1": counts(1)}, ensemble)


def test_overfitting_report_compares_trained_apf_and_held_out():
    results = {"att-1": counts(90), "att-2": counts(70), "apf": counts(60),
               "att-3": counts(40), "att-4": counts(50)}
    report = overfitting_report(results, trained_against=["att-1", "att-2"],
                                held_out=["att-3", "att-4"])
    assert report.trained.success_rate == pytest.approx(0.8)
    assert report.trained.episodes == 200 and report.trained.successes == 160
    assert report.apf.success_rate == pytest.approx(0.6)
    assert report.held_out.success_rate == pytest.approx(0.45)
    assert report.gap_vs_apf == pytest.approx(0.2)
    assert report.gap_vs_held_out == pytest.approx(0.35)
    no_held_out = overfitting_report(results, ["apf", "att-1"])
    assert no_held_out.held_out is None and no_held_out.gap_vs_held_out is None


def test_overfitting_report_rejects_bad_groups():
    results = {"att-1": counts(90), "apf": counts(60)}
    with pytest.raises(ValueError, match="empty"):
        overfitting_report(results, [])
    with pytest.raises(ValueError, match=r"\['att-1'\].*both"):
        overfitting_report(results, ["att-1"], held_out=["att-1"])
    with pytest.raises(ValueError, match="att-9"):
        overfitting_report(results, ["att-1"], held_out=["att-9"])
    with pytest.raises(ValueError, match="APF"):
        overfitting_report({"att-1": counts(1)}, ["att-1"])


def test_opponents_older_than_a_snapshot_were_met_and_younger_ones_are_held_out():
    from arboids.league.domain.ensembles import split_by_age

    ids = {"apf": 2, "attacker-p1": 4, "attacker-p3": 7}
    assert split_by_age(ids, member_id=5) == (["apf", "attacker-p1"], ["attacker-p3"])


def test_a_pool_mixture_gives_the_scripted_member_its_share_and_splits_the_rest():
    pool = {"apf": True, "a-1": False, "a-2": False, "a-3": False, "a-4": False}
    assert pool_mixture(pool, 0.5) == {"apf": 0.5, "a-1": 0.125, "a-2": 0.125, "a-3": 0.125,
                                       "a-4": 0.125}
    assert pool_mixture(pool, 0.0)["apf"] == 0.0
    # A pool of only the scripted member, or only learned ones, gets the whole mixture.
    assert pool_mixture({"apf": True}, 0.2) == {"apf": 1.0}
    assert pool_mixture({"a-1": False, "a-2": False}, 0.7) == {"a-1": 0.5, "a-2": 0.5}
    with pytest.raises(ValueError, match="empty"):
        pool_mixture({}, 0.5)
    with pytest.raises(ValueError, match="scripted_weight"):
        pool_mixture(pool, 1.5)


def test_a_pool_mixture_keeps_a_named_members_share_out_of_its_group():
    pool = {"apf": True, "feint": True, "orbit": True, "a-1": False, "a-2": False}
    mixture = pool_mixture(pool, 0.5, {"apf": 0.3})
    assert mixture == pytest.approx({"apf": 0.3, "feint": 0.1, "orbit": 0.1, "a-1": 0.25, "a-2": 0.25})
    assert list(mixture) == list(pool)
    # With no learned member yet, the scripted group has the whole mixture; APF keeps its share.
    assert pool_mixture({"apf": True, "feint": True}, 0.5, {"apf": 0.3}) == pytest.approx(
        {"apf": 0.3, "feint": 0.7})
    with pytest.raises(ValueError, match="not in the pool: boids"):
        pool_mixture(pool, 0.5, {"boids": 0.1})
    with pytest.raises(ValueError, match=r"shares of apf, feint \(0.6\) exceed their group's 0.5"):
        pool_mixture(pool, 0.5, {"apf": 0.3, "feint": 0.3})
