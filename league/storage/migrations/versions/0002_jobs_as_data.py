"""Jobs as data: typed parameters, the runner, a log tail, start and finish times, cancelled.

Revision ID: 0002
Revises: 0001
Create Date: 2026-12-15
"""

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op

revision: str = "0002"
down_revision: str | None = "0001"
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None

STATUSES_BEFORE = "'queued', 'running', 'succeeded', 'failed'"
STATUSES = STATUSES_BEFORE + ", 'cancelled'"
RUNNERS = "'local', 'ray'"


def upgrade() -> None:
    # Rows of older jobs get the defaults (a job launched as a local process, no parameters
    # kept), which are then dropped: the application always writes these columns itself.
    with op.batch_alter_table("jobs") as batch:
        batch.add_column(sa.Column("params", sa.JSON(), nullable=False, server_default="{}"))
        batch.add_column(sa.Column("runner", sa.String(8), nullable=False,
                                   server_default="local"))
        batch.add_column(sa.Column("log_tail", sa.String(4000), nullable=False,
                                   server_default=""))
        batch.add_column(sa.Column("host", sa.String(255), nullable=True))
        batch.add_column(sa.Column("started_at", sa.DateTime(timezone=True), nullable=True))
        batch.add_column(sa.Column("finished_at", sa.DateTime(timezone=True), nullable=True))
        batch.drop_constraint("ck_jobs_status_valid", type_="check")
        batch.create_check_constraint("ck_jobs_status_valid", f"status IN ({STATUSES})")
        batch.create_check_constraint("ck_jobs_runner_valid", f"runner IN ({RUNNERS})")
    with op.batch_alter_table("jobs") as batch:
        for column in ("params", "runner", "log_tail"):
            batch.alter_column(column, server_default=None)


def downgrade() -> None:
    op.execute("UPDATE jobs SET status = 'failed' WHERE status = 'cancelled'")
    with op.batch_alter_table("jobs") as batch:
        batch.drop_constraint("ck_jobs_runner_valid", type_="check")
        batch.drop_constraint("ck_jobs_status_valid", type_="check")
        batch.create_check_constraint("ck_jobs_status_valid", f"status IN ({STATUSES_BEFORE})")
        for column in ("finished_at", "started_at", "host", "log_tail", "runner", "params"):
            batch.drop_column(column)
