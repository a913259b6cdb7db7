"""Cross-play evaluation as Ray tasks on the session's local Ray instance."""

import pytest
from arboids.envs.config import EnvConfig
from arboids.envs.rollout import count_outcomes, play
from arboids.league.domain.ratings import leaderboards
from arboids.league.evaluation import (
    CellSpec,
    Member,
    cell_seed,
    cross_play_cells,
    evaluate_against,
    evaluate_cells,
)

CFG = EnvConfig()
BOIDS = [Member("boids-a", "boids"), Member("boids-b", "boids")]
APF = [Member("apf", "apf"), Member("apf-b", "apf")]


def test_cells_are_reproducible_and_independent_of_their_neighbours(ray_local):
    cells = cross_play_cells(BOIDS, APF)
    first = evaluate_cells(cells, episodes=20, seed=5, env_cfg=CFG)
    again = evaluate_cells(cells[::-1], episodes=20, seed=5, env_cfg=CFG)
    alone = evaluate_cells(cells[:1], episodes=20, seed=5, env_cfg=CFG)
    assert [r.counts for r in first] == [r.counts for r in again[::-1]]
    assert alone[0].counts == first[0].counts
    assert [(r.defender_id, r.attacker_id) for r in first] == [
        (c.defender_id, c.attacker_id) for c in cells]  # input order, not completion order
    # The cell plays exactly the episodes its derived seed gives, as a local `play` would.
    local = play(CFG, BOIDS[0].controller("defender"), APF[0].controller("attacker"), 20,
                 cell_seed(5, "boids-a", "apf"))
    assert first[0].cell_seed == cell_seed(5, "boids-a", "apf")
    assert first[0].counts == count_outcomes(local)
    other_seed = evaluate_cells(cells, episodes=20, seed=6, env_cfg=CFG)
    assert [r.counts for r in other_seed] != [r.counts for r in first]


def test_boids_against_apf_is_plausible_and_streams_results(ray_local):
    seen = []
    results = evaluate_cells(cross_play_cells(BOIDS[:1], APF), episodes=100, seed=0,
                             env_cfg=CFG, on_result=seen.append)
    assert sorted(r.attacker_id for r in seen) == ["apf", "apf-b"]
    for r in results:
        assert r.counts.episodes == 100 and r.node_id and r.wall_s > 0
        # SPEC section 8: Boids sits near 45 % at L = 2; allow for 100-episode noise.
        assert 0.25 < r.counts.success_rate < 0.8, r.counts
    boards = leaderboards(results)  # results are rating cells as they are
    assert {r.member_id for r in boards["attacker"]} == {"apf", "apf-b"}


def test_evaluate_against_a_learned_snapshot(ray_local, tmp_path):
    torch = pytest.importorskip("torch")
    from arboids.policies.kinds import module_spec
    from arboids.policies.snapshot import save_snapshot

    torch.manual_seed(0)
    config = {"hidden": 32}
    path = save_snapshot(module_spec("attacker_sac", config).build(), "attacker_sac", config,
                         tmp_path / "att-1")
    counts = evaluate_against(BOIDS[0], [APF[0], Member("att-1", "attacker_sac", str(path))],
                              episodes=10, seed=0, env_cfg=CFG)
    assert set(counts) == {"apf", "att-1"} and counts["att-1"].episodes == 10


@pytest.mark.parametrize("kind, path, role, match", [
    ("apf", None, "defender", "attacker side"),
    ("boids", None, "attacker", "defender side"),
    ("arboids", None, "defender", "needs a snapshot directory"),
    ("alphazero", "x", "defender", "'alphazero'"),
    ("boids", None, "referee", "'referee'"),
])
def test_a_member_with_a_bad_kind_side_or_path_is_refused(kind, path, role, match):
    with pytest.raises(ValueError, match=match):
        Member("m", kind, path).controller(role)


def test_a_zoo_member_plays_a_cell_with_its_parameters(ray_local):
    fixed = Member("weave-fixed", "weave", None, {"amplitude": 1.0, "wavelength": 12.0,
                                                  "phase": 0.0})
    drawn = Member("weave", "weave")
    results = evaluate_cells(cross_play_cells(BOIDS[:1], [fixed, drawn]), 30, 2, CFG)
    assert [r.counts.episodes for r in results] == [30, 30]
    local = play(CFG, BOIDS[0].controller("defender"), fixed.controller("attacker"), 30,
                 cell_seed(2, "boids-a", "weave-fixed"))
    assert results[0].counts == count_outcomes(local)


def test_evaluate_cells_rejects_bad_arguments():
    cell = CellSpec(BOIDS[0], APF[0])
    with pytest.raises(ValueError, match="repeat"):
        evaluate_cells([cell, cell], 10, 0, CFG)
    with pytest.raises(ValueError, match="0"):
        evaluate_cells([cell], 0, 0, CFG)
    with pytest.raises(ValueError, match="'7'"):
        evaluate_cells([cell], 10, "7", CFG)
    assert evaluate_cells([], 10, 0, CFG) == []
