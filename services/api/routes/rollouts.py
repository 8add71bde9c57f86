"""Single rollouts and their replay data."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException, status

from services.api.deps import ReadSession
from services.api.responses import PROTECTED, declare
from services.api.routes.params import Id
from services.api.schemas import RolloutOut, TrajectoryOut
from services.store.models import Replay, Rollout
from services.store.replay import decode

router = APIRouter(prefix="/rollouts", tags=["rollouts"], responses=PROTECTED)


@router.get("/{rollout_id}", response_model=RolloutOut, responses=declare(404, 422))
def get_rollout(rollout_id: Id, session: ReadSession) -> RolloutOut:
    rollout = session.get(Rollout, rollout_id)
    if rollout is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no rollout {rollout_id}")
    return RolloutOut.model_validate(rollout)


@router.get("/{rollout_id}/trajectory", response_model=TrajectoryOut,
            responses=declare(404, 422))
def get_trajectory(rollout_id: Id, session: ReadSession) -> TrajectoryOut:
    """The recorded time series (downsampled for replay) as JSON arrays."""
    replay = session.get(Replay, rollout_id)
    if replay is None:
        raise HTTPException(status.HTTP_404_NOT_FOUND, f"no trajectory for rollout {rollout_id}")
    return TrajectoryOut(rollout_id=rollout_id, encoding=replay.encoding, data=decode(replay.data))
