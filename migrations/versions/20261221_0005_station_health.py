"""Station health: each pass's quality and every pad-load channel's state as the detector saw
them (``pass_health``, ``channel_health``), written when the pass is assessed.

Revision ID: 0005
Revises: 0004
Create Date: 2026-12-21 20:25:25.057840
"""

from __future__ import annotations

from collections.abc import Sequence

import sqlalchemy as sa
from alembic import op


revision: str = '0005'
down_revision: str | None = '0004'
branch_labels: str | Sequence[str] | None = None
depends_on: str | Sequence[str] | None = None


def upgrade() -> None:
    op.create_table('channel_health',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('pass_id', sa.Integer(), nullable=False),
    sa.Column('sleeper', sa.Integer(), nullable=False),
    sa.Column('rail', sa.String(length=10), nullable=False),
    sa.Column('state', sa.String(length=20), nullable=False),
    sa.Column('flags', sa.JSON(), nullable=False),
    sa.Column('used', sa.Boolean(), nullable=False),
    sa.Column('working', sa.Boolean(), nullable=False),
    sa.Column('noise_n', sa.Float(), nullable=True),
    sa.Column('offset_n', sa.Float(), nullable=True),
    sa.Column('drift_n_per_s', sa.Float(), nullable=True),
    sa.Column('relative_response', sa.Float(), nullable=True),
    sa.Column('saturated_fraction', sa.Float(), nullable=True),
    sa.Column('message', sa.Text(), nullable=True),
    sa.CheckConstraint("rail IN ('left', 'right')", name=op.f('ck_channel_health_rail')),
    sa.CheckConstraint("state IN ('ok', 'inverted', 'dead', 'saturated', 'low_response', 'drifting', 'noisy')", name=op.f('ck_channel_health_state')),
    sa.ForeignKeyConstraint(['pass_id'], ['passes.id'], name=op.f('fk_channel_health_pass_id_passes'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_channel_health')),
    sa.UniqueConstraint('pass_id', 'sleeper', 'rail', name=op.f('uq_channel_health_pass_id'))
    )
    op.create_table('pass_health',
    sa.Column('id', sa.Integer(), nullable=False),
    sa.Column('pass_id', sa.Integer(), nullable=False),
    sa.Column('job_id', sa.Integer(), nullable=False),
    sa.Column('station_id', sa.String(length=100), nullable=False),
    sa.Column('recorded_at', sa.DateTime(timezone=True), nullable=False),
    sa.Column('analysed', sa.Boolean(), nullable=False),
    sa.Column('error', sa.Text(), nullable=True),
    sa.Column('flags', sa.JSON(), nullable=False),
    sa.Column('notes', sa.JSON(), nullable=False),
    sa.Column('quiet_before_m', sa.Float(), nullable=True),
    sa.Column('quiet_after_m', sa.Float(), nullable=True),
    sa.Column('covered_m', sa.JSON(), nullable=True),
    sa.Column('wheels_not_covered', sa.Integer(), nullable=False),
    sa.Column('noise_floor_n', sa.JSON(), nullable=True),
    sa.Column('channels', sa.Integer(), nullable=False),
    sa.Column('working_channels', sa.Integer(), nullable=False),
    sa.Column('created_at', sa.DateTime(timezone=True), nullable=False),
    sa.ForeignKeyConstraint(['job_id'], ['jobs.id'], name=op.f('fk_pass_health_job_id_jobs'), ondelete='CASCADE'),
    sa.ForeignKeyConstraint(['pass_id'], ['passes.id'], name=op.f('fk_pass_health_pass_id_passes'), ondelete='CASCADE'),
    sa.PrimaryKeyConstraint('id', name=op.f('pk_pass_health')),
    sa.UniqueConstraint('pass_id', name=op.f('uq_pass_health_pass_id'))
    )
    with op.batch_alter_table('pass_health', schema=None) as batch_op:
        batch_op.create_index('ix_pass_health_station_recorded', ['station_id', 'recorded_at'], unique=False)



def downgrade() -> None:
    with op.batch_alter_table('pass_health', schema=None) as batch_op:
        batch_op.drop_index('ix_pass_health_station_recorded')

    op.drop_table('pass_health')
    op.drop_table('channel_health')
