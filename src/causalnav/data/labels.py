"""Training labels: the direction of the next displacement in the drone's heading frame, or
(:func:`target_labels`) the direction to the task's target from each record (an error, never a
NaN label, for a task with no target).

For record i, ``d_i = p(i+1) - p(i)`` (world frame, metres) is rotated by ``-yaw(i)`` about the
world z axis (the heading frame: x forward, y left, z up; roll and pitch are ignored) and scaled
to unit length. Records whose displacement is shorter than ``eps`` (the drone hovers) carry the
previous label; leading zero-length records take the first valid label. An episode in which the
drone never moves has no labels (``None``).
"""

from __future__ import annotations

import numpy as np

from causalnav.errors import DataError
from causalnav.geometry import quaternion_yaw, world_to_heading

#: Displacements shorter than this (metres per record) count as zero-length.
ZERO_DISPLACEMENT_M = 1e-6


def direction_labels(
    position: np.ndarray, quaternion: np.ndarray, eps: float = ZERO_DISPLACEMENT_M
) -> np.ndarray | None:
    """Labels ``float32 (T-1, 3)`` for an episode with ``position (T, 3)`` and ``quaternion (T, 4)``.

    Label i is the unit vector of ``p(i+1) - p(i)`` in the heading frame at record i; zero-length
    displacements carry the previous label (see the module docstring). Returns ``None`` when no
    displacement is longer than ``eps`` (or T < 2).
    """
    position = np.asarray(position, dtype=np.float64)
    if position.shape[0] < 2:
        return None
    disp = np.diff(position, axis=0)
    local = world_to_heading(disp, quaternion_yaw(np.asarray(quaternion)[:-1]))
    norm = np.linalg.norm(local, axis=1)
    valid = norm > eps
    if not valid.any():
        return None
    unit = np.zeros_like(local)
    unit[valid] = local[valid] / norm[valid, None]
    # forward-fill: index of the last valid record at or before i; leading ones take the first
    idx = np.where(valid, np.arange(len(valid)), -1)
    idx = np.maximum.accumulate(idx)
    idx[idx < 0] = int(np.argmax(valid))
    return unit[idx].astype(np.float32)


def target_labels(position: np.ndarray, target: np.ndarray, quaternion: np.ndarray,
                  task: str | None = None, where: str = "") -> np.ndarray:
    """Labels ``float32 (T, 3)``: the unit vector from the drone to the target at each record, in
    its heading frame (x forward, y left, z up), from the recorded (privileged) state.

    ``target (T, 3)`` is the task's ``face`` recorded at each step (static and occlusion: the
    target cube, also while it is hidden; chase: the cube on the look-ahead point; hiking: the
    blaze being flown to): the straight line a pilot that sees it would fly. A record sitting on
    its target (closer than :data:`ZERO_DISPLACEMENT_M`) is NaN, which the loss leaves out.

    Raises ``DataError`` naming ``task`` (and ``where``, e.g. the episode) when any record has no
    target (a NaN row): such a task has nothing to label, and its records are never trained on
    as NaN labels.
    """
    target = np.asarray(target, dtype=np.float64)
    missing = ~np.isfinite(target).all(axis=1)
    if missing.any():
        at = f" ({where})" if where else ""
        raise DataError(
            f"task {task or 'unknown'!r} has no target to label at {int(missing.sum())} of {len(target)} "
            f"records{at}: --label target needs the task's target (its `face`) at every record; "
            "train this data with --label expert or --label displacement")
    d = target - np.asarray(position, dtype=np.float64)
    local = world_to_heading(d, quaternion_yaw(np.asarray(quaternion)))
    with np.errstate(invalid="ignore", divide="ignore"):
        norm = np.linalg.norm(local, axis=1, keepdims=True)
        unit = np.where(norm > ZERO_DISPLACEMENT_M, local / norm, np.nan)
    return unit.astype(np.float32)
