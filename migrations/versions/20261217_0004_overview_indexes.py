"""Indexes of the dashboard's overview: assessments by pass and wheel (covering the counts by
level), passes by processing time, alarms by update time.

Revision ID: 0004
Revises: 0003
Create Date: 2026-12-17 07:40:00.000000
"""

from __future__ import annotations

from collections.abc import Sequence

from alembic import op


revision: str = '0004'
down_revision: str | None = '0003'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    with op.batch_alter_table('assessments', schema=None) as batch_op:
        batch_op.create_index(
            'ix_assessments_pass_wheel',
            ['pass_id', 'wheel_id', 'current', 'level', 'speed_limit_kmh'],
            unique=False,
        )
    with op.batch_alter_table('passes', schema=None) as batch_op:
        batch_op.create_index('ix_passes_processed_at', ['processed_at'], unique=False)
    with op.batch_alter_table('alarms', schema=None) as batch_op:
        batch_op.create_index('ix_alarms_updated_at', ['updated_at'], unique=False)


def downgrade() -> None:
    with op.batch_alter_table('alarms', schema=None) as batch_op:
        batch_op.drop_index('ix_alarms_updated_at')
    with op.batch_alter_table('passes', schema=None) as batch_op:
        batch_op.drop_index('ix_passes_processed_at')
    with op.batch_alter_table('assessments', schema=None) as batch_op:
        batch_op.drop_index('ix_assessments_pass_wheel')
