"""PFSP weights, the win-rate tracker and the per-episode opponent sampler."""

import numpy as np
import pytest

from arboids.training.sampling import OpponentSampler, WinRateTracker, pfsp_weights


def test_pfsp_weightings_match_their_definitions():
    p = np.array([0.2, 0.5, 0.9])
    hard = pfsp_weights(p, "hard", k=2.0)
    np.testing.assert_allclose(hard, (1 - p) ** 2 / ((1 - p) ** 2).sum())
    var = pfsp_weights(p, "var")
    np.testing.assert_allclose(var, p * (1 - p) / (p * (1 - p)).sum())
    assert pfsp_weights({"a": 0.2, "b": 0.9}) == pytest.approx({"a": 0.64 / 0.65, "b": 0.01 / 0.65})


def test_pfsp_all_zero_weights_fall_back_to_uniform():
    np.testing.assert_allclose(pfsp_weights([1.0, 1.0], "hard"), [0.5, 0.5])
    np.testing.assert_allclose(pfsp_weights([0.0, 1.0, 1.0], "var"), [1 / 3] * 3)


@pytest.mark.parametrize("kwargs, match", [
    ({"win_rates": [0.5, 1.2]}, r"\[0, 1\]"),
    ({"win_rates": [np.nan]}, r"\[0, 1\]"),
    ({"win_rates": []}, "non-empty"),
    ({"win_rates": [0.5], "weighting": "soft"}, "'soft'"),
    ({"win_rates": [0.5], "k": -1.0}, "-1.0"),
])
def test_pfsp_rejects_bad_input(kwargs, match):
    with pytest.raises(ValueError, match=match):
        pfsp_weights(**kwargs)


def test_pfsp_weights_move_toward_the_opponents_the_learner_loses_to():
    tracker = WinRateTracker(window=50)
    sampler = OpponentSampler("pfsp", ["weak", "strong", "even"], tracker=tracker)
    before = sampler.probabilities()
    assert before == pytest.approx({"weak": 1 / 3, "strong": 1 / 3, "even": 1 / 3})  # the prior
    rng = np.random.default_rng(0)
    for _ in range(40):  # the learner beats "weak", loses to "strong", splits against "even"
        tracker.record("weak", True)
        tracker.record("strong", False)
        tracker.record("even", bool(rng.random() < 0.5))
    after = sampler.probabilities()
    assert after["strong"] > before["strong"] and after["weak"] < before["weak"]
    assert after["strong"] > after["even"] > after["weak"]
    # Turning the tables moves the weights back.
    for _ in range(50):
        tracker.record("weak", False)
        tracker.record("strong", True)
    flipped = sampler.probabilities()
    assert flipped["weak"] > flipped["even"] > flipped["strong"]


def test_var_weighting_prefers_even_opponents():
    tracker = WinRateTracker()
    for won in [True] * 20 + [False] * 20:
        tracker.record("even", won)
    for _ in range(20):
        tracker.record("weak", True)
    probs = OpponentSampler("pfsp", ["weak", "even"], tracker=tracker,
                            weighting="var").probabilities()
    assert probs["even"] > 0.8


def test_tracker_window_prior_and_episodes():
    tracker = WinRateTracker(window=4, prior=0.5, prior_episodes=2.0)
    assert tracker.win_rate("new") == 0.5 and tracker.episodes("new") == 0
    tracker.record("a", True)
    assert tracker.win_rate("a") == pytest.approx(2 / 3)  # (1 + 1) / (1 + 2)
    for _ in range(10):
        tracker.record("a", False)
    assert tracker.episodes("a") == 4  # only the window counts
    assert tracker.win_rate("a") == pytest.approx(1 / 6)
    assert tracker.history("a") == [False] * 4 and tracker.history("new") == []
    assert WinRateTracker(prior=0.3, prior_episodes=0).win_rate("x") == 0.3
    with pytest.raises(ValueError, match="window"):
        WinRateTracker(window=0)
    with pytest.raises(ValueError, match="1.5"):
        WinRateTracker(prior=1.5)


def test_sampling_is_deterministic_in_the_episode_id():
    sampler = OpponentSampler("uniform", [f"m{i}" for i in range(5)])
    episode = "3f2a9c1e0b7d4e5f8a6b2c1d0e9f8a7b"  # RLlib episode ids are hex strings
    assert len({sampler.sample(episode) for _ in range(10)}) == 1
    assert sampler.sample(7) == sampler.sample(7)
    picks = {sampler.sample(f"episode-{i}") for i in range(200)}
    assert picks == set(sampler.pool)  # different episodes reach every member
    rng_a, rng_b = np.random.default_rng(3), np.random.default_rng(3)
    assert [sampler.sample(rng_a) for _ in range(20)] == [sampler.sample(rng_b) for _ in range(20)]


def test_latest_mode_follows_new_snapshots():
    sampler = OpponentSampler("latest", ["apf"])
    assert sampler.sample(1) == "apf"
    sampler.add("attacker-p1")
    assert {sampler.sample(i) for i in range(20)} == {"attacker-p1"}
    with pytest.raises(ValueError, match="already"):
        sampler.add("apf")


def test_uniform_mode_frequencies():
    sampler = OpponentSampler("uniform", ["a", "b", "c", "d"])
    counts = {m: 0 for m in sampler.pool}
    for i in range(4000):
        counts[sampler.sample(i)] += 1
    assert all(abs(c / 4000 - 0.25) < 0.03 for c in counts.values())


def test_ensemble_mode_uses_the_mixing_weights():
    sampler = OpponentSampler("ensemble", mixture={"apf": 3.0, "att-1": 1.0, "att-2": 0.0})
    assert sampler.probabilities() == pytest.approx({"apf": 0.75, "att-1": 0.25, "att-2": 0.0})
    picks = [sampler.sample(i) for i in range(2000)]
    assert "att-2" not in picks and abs(picks.count("apf") / 2000 - 0.75) < 0.03
    with pytest.raises(ValueError, match="fixed"):
        sampler.add("att-3")


def test_pfsp_shares_fix_named_members_and_pfsp_splits_the_rest():
    tracker = WinRateTracker(window=10, prior_episodes=0)
    for _ in range(10):  # the learner always beats apf and a, and always loses to b
        tracker.record("apf", True)
        tracker.record("a", True)
        tracker.record("b", False)
    plain = OpponentSampler("pfsp", ["apf", "a", "b"], tracker=tracker)
    assert plain.probabilities() == pytest.approx({"apf": 0.0, "a": 0.0, "b": 1.0})
    shared = OpponentSampler("pfsp", ["apf", "a", "b"], tracker=tracker, shares={"apf": 0.25})
    assert shared.probabilities() == pytest.approx({"apf": 0.25, "a": 0.0, "b": 0.75})
    picks = [shared.sample(i) for i in range(2000)]
    assert "a" not in picks and abs(picks.count("apf") / 2000 - 0.25) < 0.03
    # Shares over the whole pool are its mixture.
    only = OpponentSampler("pfsp", ["apf", "b"], tracker=tracker, shares={"apf": 0.2, "b": 0.2})
    assert only.probabilities() == pytest.approx({"apf": 0.5, "b": 0.5})


@pytest.mark.parametrize("args, kwargs, match", [
    (("best",), {}, "'best'"),
    (("uniform", ["a"]), {"shares": {"a": 0.5}}, "for mode 'pfsp'"),
    (("pfsp", ["a"]), {"shares": {"b": 0.5}}, "not in the pool: b"),
    (("pfsp", ["a", "b"]), {"shares": {"a": 0.7, "b": 0.6}}, "more than 1"),
    (("pfsp", ["a"]), {"shares": {"a": 0.0}}, "must lie in"),
    (("ensemble",), {}, "needs a mixture"),
    (("ensemble", ["a"]), {"mixture": {"a": 1.0}}, "no pool"),
    (("uniform", ["a"]), {"mixture": {"a": 1.0}}, "only used"),
    (("ensemble",), {"mixture": {"a": 0.0}}, "not all be zero"),
    (("ensemble",), {"mixture": {"a": 1.0, "b": float("nan")}}, "finite"),
    (("pfsp", ["a"]), {"weighting": "soft"}, "'soft'"),
    (("uniform", [""]), {}, "''"),
])
def test_sampler_rejects_bad_configuration(args, kwargs, match):
    with pytest.raises(ValueError, match=match):
        OpponentSampler(*args, **kwargs)


def test_empty_pool_cannot_sample():
    with pytest.raises(ValueError, match="empty"):
        OpponentSampler("uniform").sample(0)
