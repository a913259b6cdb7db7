"""Initial schema: leagues, pool members, phases, matches, ratings, ensembles, jobs.

Revision ID: 0001
Revises:
Create Date: 2026-12-13
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0001"
down_revision: str | None = None
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

SIDES = "'defender', 'attacker'"


def _timestamp(name: str, nullable: bool = False) -> sa.Column:
    return sa.Column(name, sa.DateTime(timezone=True), nullable=nullable)


def _league_fk(table: str) -> sa.ForeignKeyConstraint:
    return sa.ForeignKeyConstraint(["league_id"], ["leagues.id"], ondelete="CASCADE",
                                   name=f"fk_{table}_league_id_leagues")


def _member_fk(table: str, column: str, ondelete: str | None = "CASCADE"):
    return sa.ForeignKeyConstraint([column], ["pool_members.id"], ondelete=ondelete,
                                   name=f"fk_{table}_{column}_pool_members")


def upgrade() -> None:
    op.create_table(
        "leagues",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("config_hash", sa.String(64), nullable=False),
        _timestamp("created_at"),
        sa.PrimaryKeyConstraint("id", name="pk_leagues"),
        sa.UniqueConstraint("name", name="uq_leagues_name"),
    )
    op.create_table(
        "pool_members",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("league_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(64), nullable=False),
        sa.Column("side", sa.String(16), nullable=False),
        sa.Column("kind", sa.String(32), nullable=False),
        sa.Column("phase", sa.Integer(), nullable=True),
        sa.Column("env_steps", sa.Integer(), nullable=False),
        sa.Column("parent_id", sa.Integer(), nullable=True),
        sa.Column("config_hash", sa.String(64), nullable=True),
        sa.Column("path", sa.String(255), nullable=True),
        _timestamp("created_at"),
        sa.CheckConstraint(f"side IN ({SIDES})", name="ck_pool_members_side_valid"),
        _league_fk("pool_members"),
        _member_fk("pool_members", "parent_id", ondelete=None),
        sa.PrimaryKeyConstraint("id", name="pk_pool_members"),
        sa.UniqueConstraint("league_id", "name", name="uq_pool_members_league_id_name"),
    )
    op.create_table(
        "phases",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("league_id", sa.Integer(), nullable=False),
        sa.Column("index", sa.Integer(), nullable=False),
        sa.Column("side", sa.String(16), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("env_steps", sa.Integer(), nullable=False),
        sa.Column("target_steps", sa.Integer(), nullable=False),
        _timestamp("started_at", nullable=True),
        _timestamp("finished_at", nullable=True),
        sa.CheckConstraint(f"side IN ({SIDES})", name="ck_phases_side_valid"),
        sa.CheckConstraint("status IN ('pending', 'running', 'completed')",
                           name="ck_phases_status_valid"),
        _league_fk("phases"),
        sa.PrimaryKeyConstraint("id", name="pk_phases"),
        sa.UniqueConstraint("league_id", "index", name="uq_phases_league_id_index"),
    )
    op.create_table(
        "matches",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("defender_id", sa.Integer(), nullable=False),
        sa.Column("attacker_id", sa.Integer(), nullable=False),
        sa.Column("seed", sa.Integer(), nullable=False),
        *(sa.Column(name, sa.Integer(), nullable=False) for name in
          ("episodes", "successes", "capture", "breach", "collision", "timeout", "passed")),
        _timestamp("created_at"),
        sa.CheckConstraint("successes <= episodes", name="ck_matches_successes_bounded"),
        _member_fk("matches", "defender_id"),
        _member_fk("matches", "attacker_id"),
        sa.PrimaryKeyConstraint("id", name="pk_matches"),
        sa.UniqueConstraint("defender_id", "attacker_id", "seed",
                            name="uq_matches_defender_id_attacker_id_seed"),
    )
    op.create_table(
        "ratings",
        sa.Column("member_id", sa.Integer(), nullable=False),
        sa.Column("role", sa.String(16), nullable=False),
        sa.Column("mu", sa.Float(), nullable=False),
        sa.Column("sigma", sa.Float(), nullable=False),
        _timestamp("updated_at"),
        sa.CheckConstraint(f"role IN ({SIDES})", name="ck_ratings_role_valid"),
        _member_fk("ratings", "member_id"),
        sa.PrimaryKeyConstraint("member_id", "role", name="pk_ratings"),
    )
    op.create_table(
        "ensembles",
        sa.Column("id", sa.Integer(), nullable=False),
        sa.Column("league_id", sa.Integer(), nullable=False),
        sa.Column("name", sa.String(64), nullable=False),
        _timestamp("created_at"),
        _league_fk("ensembles"),
        sa.PrimaryKeyConstraint("id", name="pk_ensembles"),
        sa.UniqueConstraint("league_id", "name", name="uq_ensembles_league_id_name"),
    )
    op.create_table(
        "ensemble_members",
        sa.Column("ensemble_id", sa.Integer(), nullable=False),
        sa.Column("member_id", sa.Integer(), nullable=False),
        sa.Column("weight", sa.Float(), nullable=False),
        sa.CheckConstraint("weight > 0", name="ck_ensemble_members_weight_positive"),
        sa.ForeignKeyConstraint(["ensemble_id"], ["ensembles.id"], ondelete="CASCADE",
                                name="fk_ensemble_members_ensemble_id_ensembles"),
        _member_fk("ensemble_members", "member_id"),
        sa.PrimaryKeyConstraint("ensemble_id", "member_id", name="pk_ensemble_members"),
    )
    op.create_table(
        "jobs",
        sa.Column("id", sa.String(32), nullable=False),
        sa.Column("league_id", sa.Integer(), nullable=False),
        sa.Column("kind", sa.String(16), nullable=False),
        sa.Column("status", sa.String(16), nullable=False),
        sa.Column("progress", sa.Float(), nullable=False),
        sa.Column("message", sa.String(1000), nullable=False),
        sa.Column("pid", sa.Integer(), nullable=True),
        _timestamp("created_at"),
        _timestamp("updated_at"),
        sa.CheckConstraint("status IN ('queued', 'running', 'succeeded', 'failed')",
                           name="ck_jobs_status_valid"),
        _league_fk("jobs"),
        sa.PrimaryKeyConstraint("id", name="pk_jobs"),
    )
    for table, column in [("pool_members", "league_id"), ("phases", "league_id"),
                          ("matches", "defender_id"), ("matches", "attacker_id"),
                          ("ensembles", "league_id"), ("jobs", "league_id")]:
        op.create_index(f"ix_{table}_{column}", table, [column])


def downgrade() -> None:
    for table in ("jobs", "ensemble_members", "ensembles", "ratings", "matches", "phases",
                  "pool_members", "leagues"):
        op.drop_table(table)
