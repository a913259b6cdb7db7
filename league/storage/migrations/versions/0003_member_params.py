"""Pool members carry parameters: a scripted member's values or ranges (the attacker zoo).

Revision ID: 0003
Revises: 0002
Create Date: 2026-12-18
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0003"
down_revision: str | None = "0002"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    # Members of older leagues are Boids, APF and snapshots: none of them takes parameters.
    with op.batch_alter_table("pool_members") as batch:
        batch.add_column(sa.Column("params", sa.JSON(), nullable=False, server_default="{}"))
    with op.batch_alter_table("pool_members") as batch:
        batch.alter_column("params", server_default=None)


def downgrade() -> None:
    with op.batch_alter_table("pool_members") as batch:
        batch.drop_column("params")
