"""The in-memory form of one recorded expert episode: named arrays at 20 Hz plus attributes.

The expert pilot returns an :class:`Episode`; the store writes it to one Zarr group and reads it
back. ``T`` is the number of records (one per 50 ms control step), ``H = W`` the image size, ``K``
the number of markers, ``M`` the number of mocap bodies.

| array        | dtype   | shape         | meaning                                         |
|--------------|---------|---------------|-------------------------------------------------|
| ``image``    | uint8   | (T, H, W, 3)  | RGB the expert saw (after weather)              |
| ``position`` | float64 | (T, 3)        | world frame, metres                             |
| ``quaternion``| float64| (T, 4)        | w x y z, body -> world                          |
| ``velocity`` | float64 | (T, 3)        | world frame, m/s                                |
| ``command``  | float32 | (T, 4)        | expert's (vx, vy, vz m/s world, yaw rad)        |
| ``target``   | float64 | (T, 3)        | current target/marker position (NaN if none)    |
| ``markers``  | float64 | (T, K, 3)     | all marker positions (NaN when hidden)          |
| ``phase``    | int16   | (T,)          | task phase (e.g. hiking marker index)           |
| ``collision``| bool    | (T,)          | contact of the drone's collision geom           |
| ``qpos``     | float64 | (T, nq)       | MuJoCo qpos, for re-rendering                   |
| ``qvel``     | float64 | (T, nv)       | MuJoCo qvel                                     |
| ``mocap_pos``| float64 | (T, M, 3)     | MuJoCo mocap body positions                     |
| ``label``    | float32 | (T, 3)        | the expert's wanted direction, heading frame    |
|              |         |               | (unit; NaN where it could not label the state)  |
| ``flown_by`` | int8    | (T,)          | who flew the step: 0 expert, 1 learner, 2 noise |
|              |         |               | (the expert's command plus injected noise)      |
| ``labelled`` | bool    | (T,)          | whether the expert could label the state        |

The last three (:data:`LABEL_ARRAYS`) are the expert labels of dataset format 2: every episode
written since carries them; episodes of format 1 (written before) have none, and read with the
displacement labels of :mod:`causalnav.data.labels` only. The label is the direction the expert
*wants* to fly from the recorded state (its pure-pursuit velocity, before its acceleration
limit), so it depends on the state alone, not on who flew the steps before.

Attributes (JSON-able dict, keys in :data:`REQUIRED_ATTRS` must be present; the others in
:data:`KNOWN_ATTRS` are recommended): ``env_id``, ``task``, ``weather``, ``episode_seed``,
``world_seed``, ``image_size``, ``control_rate_hz``; and ``world`` (``WorldSpec.to_dict()``),
``task_config``, ``weather_intensity``, ``pilot_config`` (the recorded pilot's settings, e.g.
``ExpertConfig`` as a dict), ``pilot_stats`` (its counters), ``camera`` (camera settings used by
``data export``: ``fovy_deg``, ``pos`` (3,) and ``quat`` (4,) of the camera in the drone body
frame), ``code_version``, ``reason``.

Episodes written before the renames store ``pilot_config`` as ``expert`` and ``pilot_stats`` as
``expert_stats`` (:data:`LEGACY_ATTRS`); read them with :func:`pilot_config` and
:func:`pilot_stats`, which accept both.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from causalnav.errors import DataError

IMAGE = "image"
POSITION = "position"
QUATERNION = "quaternion"
VELOCITY = "velocity"
COMMAND = "command"
TARGET = "target"
MARKERS = "markers"
PHASE = "phase"
COLLISION = "collision"
QPOS = "qpos"
QVEL = "qvel"
MOCAP_POS = "mocap_pos"
LABEL = "label"
FLOWN_BY = "flown_by"
LABELLED = "labelled"

#: ``flown_by`` codes: the expert's clean command, the learner's command, the expert's command
#: with injected noise.
FLOWN_BY_EXPERT, FLOWN_BY_LEARNER, FLOWN_BY_NOISE = 0, 1, 2
FLOWN_BY_NAMES = {FLOWN_BY_EXPERT: "expert", FLOWN_BY_LEARNER: "learner", FLOWN_BY_NOISE: "noise"}

#: name -> (dtype, trailing shape). ``None`` in the trailing shape means "any size"; the string
#: ``"image"`` is resolved to (H, W, 3). The leading axis is always T.
ARRAY_SPECS: dict[str, tuple[np.dtype, tuple[int | None, ...]]] = {
    IMAGE: (np.dtype(np.uint8), (None, None, 3)),
    POSITION: (np.dtype(np.float64), (3,)),
    QUATERNION: (np.dtype(np.float64), (4,)),
    VELOCITY: (np.dtype(np.float64), (3,)),
    COMMAND: (np.dtype(np.float32), (4,)),
    TARGET: (np.dtype(np.float64), (3,)),
    MARKERS: (np.dtype(np.float64), (None, 3)),
    PHASE: (np.dtype(np.int16), ()),
    COLLISION: (np.dtype(np.bool_), ()),
    QPOS: (np.dtype(np.float64), (None,)),
    QVEL: (np.dtype(np.float64), (None,)),
    MOCAP_POS: (np.dtype(np.float64), (None, 3)),
    LABEL: (np.dtype(np.float32), (3,)),
    FLOWN_BY: (np.dtype(np.int8), ()),
    LABELLED: (np.dtype(np.bool_), ()),
}
#: All array names, in storage order.
ARRAY_NAMES: tuple[str, ...] = tuple(ARRAY_SPECS)
#: The expert-label arrays (dataset format 2): present together or not at all.
LABEL_ARRAYS: tuple[str, ...] = (LABEL, FLOWN_BY, LABELLED)
#: The arrays every episode holds (all of dataset format 1).
BASE_ARRAYS: tuple[str, ...] = tuple(n for n in ARRAY_NAMES if n not in LABEL_ARRAYS)


def present_arrays(names: object) -> tuple[str, ...]:
    """The schema arrays among ``names``, in storage order."""
    have = set(names)  # type: ignore[call-overload]
    return tuple(n for n in ARRAY_NAMES if n in have)

REQUIRED_ATTRS: tuple[str, ...] = (
    "env_id",
    "task",
    "weather",
    "episode_seed",
    "world_seed",
    "image_size",
    "control_rate_hz",
)
#: The episode attribute holding the recorded pilot's settings (was ``expert``).
PILOT_CONFIG = "pilot_config"
#: The episode attribute holding the recorded pilot's counters (was ``expert_stats``).
PILOT_STATS = "pilot_stats"
#: The episode attribute holding the rule of a shadowed flight: the learner's name, the
#: expert's share of control ``beta``, ``hold_s``, and the injected ``noise`` (absent for the
#: bare expert).
SHADOW = "shadow"
KNOWN_ATTRS: tuple[str, ...] = (
    *REQUIRED_ATTRS,
    "world",
    "task_config",
    "weather_intensity",
    PILOT_CONFIG,
    PILOT_STATS,
    SHADOW,
    "camera",
    "code_version",
    "reason",
)
#: New name -> the name episodes written before the renames store it under.
LEGACY_ATTRS: dict[str, str] = {PILOT_CONFIG: "expert", PILOT_STATS: "expert_stats"}


def _attr(attrs: dict[str, Any], name: str) -> Any:
    if name in attrs:
        return attrs[name]
    return attrs.get(LEGACY_ATTRS[name])


def pilot_config(attrs: dict[str, Any]) -> dict[str, Any]:
    """The recorded pilot's settings in an episode's ``attrs`` (``pilot_config``, or ``expert``
    in episodes written before the rename); ``{}`` when there are none."""
    return dict(_attr(attrs, PILOT_CONFIG) or {})


def pilot_stats(attrs: dict[str, Any]) -> dict[str, Any]:
    """The recorded pilot's counters in an episode's ``attrs`` (``pilot_stats``, or
    ``expert_stats`` before the rename); ``{}`` when there are none."""
    return dict(_attr(attrs, PILOT_STATS) or {})


@dataclass
class Episode:
    """One expert episode: ``arrays`` (names in :data:`ARRAY_NAMES`, leading axis T) and ``attrs``.

    Build it, then call :meth:`validate` (the store does so before writing). Arrays are kept as
    given (no copies); ``attrs`` must be JSON-serialisable.
    """

    arrays: dict[str, np.ndarray]
    attrs: dict[str, Any] = field(default_factory=dict)

    @property
    def length(self) -> int:
        """Number of records T (the leading axis of ``position``)."""
        if POSITION not in self.arrays:
            raise DataError(f"episode has no {POSITION!r} array; arrays: {sorted(self.arrays)}")
        return int(self.arrays[POSITION].shape[0])

    @property
    def image_size(self) -> tuple[int, int]:
        """Image (H, W) in pixels."""
        shape = self.arrays[IMAGE].shape
        return int(shape[1]), int(shape[2])

    def __getitem__(self, name: str) -> np.ndarray:
        return self.arrays[name]

    @property
    def array_names(self) -> tuple[str, ...]:
        """The schema arrays this episode holds, in storage order."""
        return present_arrays(self.arrays)

    @property
    def has_expert_labels(self) -> bool:
        """Whether it carries the expert-label arrays (:data:`LABEL_ARRAYS`)."""
        return all(n in self.arrays for n in LABEL_ARRAYS)

    def validate(self) -> Episode:
        """Check array names, dtypes and shapes, equal lengths and the attrs; return ``self``.

        Raises :class:`~causalnav.errors.DataError` naming the first problem found.
        """
        missing = [n for n in BASE_ARRAYS if n not in self.arrays]
        extra = [n for n in self.arrays if n not in ARRAY_SPECS]
        if missing or extra:
            raise DataError(
                f"episode arrays do not match the schema: missing {missing}, unexpected {extra}; "
                f"expected {list(BASE_ARRAYS)}, and optionally all of {list(LABEL_ARRAYS)}"
            )
        labels = [n for n in LABEL_ARRAYS if n in self.arrays]
        if labels and len(labels) != len(LABEL_ARRAYS):
            raise DataError(f"episode holds the label arrays {labels} but not all of "
                            f"{list(LABEL_ARRAYS)}; give all three or none")
        length = self.length
        if length < 1:
            raise DataError("episode has no records (T = 0); keep only episodes with records")
        for name in self.array_names:
            dtype, trailing = ARRAY_SPECS[name]
            arr = self.arrays[name]
            if not isinstance(arr, np.ndarray):
                raise DataError(f"episode array {name!r} is a {type(arr).__name__}, not a numpy array")
            if arr.dtype != dtype:
                raise DataError(f"episode array {name!r} has dtype {arr.dtype}; expected {dtype}")
            if arr.ndim != 1 + len(trailing):
                raise DataError(
                    f"episode array {name!r} has shape {arr.shape}; expected {1 + len(trailing)} "
                    f"dimensions (T, {', '.join('*' if d is None else str(d) for d in trailing)})"
                )
            if arr.shape[0] != length:
                raise DataError(
                    f"episode array {name!r} has {arr.shape[0]} records but {POSITION!r} has "
                    f"{length}; all arrays must have the same length T"
                )
            for axis, want in enumerate(trailing, start=1):
                if want is not None and arr.shape[axis] != want:
                    raise DataError(
                        f"episode array {name!r} has shape {arr.shape}; axis {axis} must be {want}"
                    )
        if self.has_expert_labels:
            flown = self.arrays[FLOWN_BY]
            if flown.size and not np.isin(flown, list(FLOWN_BY_NAMES)).all():
                raise DataError(f"episode array {FLOWN_BY!r} holds codes other than "
                                f"{FLOWN_BY_NAMES}")
        h, w = self.image_size
        if h < 1 or w < 1:
            raise DataError(f"episode images have size {h}x{w}; they must be at least 1x1")
        self._validate_attrs(h, w)
        return self

    def _validate_attrs(self, h: int, w: int) -> None:
        missing = [k for k in REQUIRED_ATTRS if k not in self.attrs]
        if missing:
            raise DataError(
                f"episode attrs lack {missing}; required attrs: {list(REQUIRED_ATTRS)}"
            )
        try:
            json.dumps(self.attrs, allow_nan=False)
        except (TypeError, ValueError) as err:
            raise DataError(f"episode attrs are not JSON-serialisable ({err}); use plain types") from err
        size = self.attrs["image_size"]
        if not isinstance(size, int) or (h, w) != (size, size):
            raise DataError(
                f"episode attr image_size={size!r} does not match the images' {h}x{w}; "
                "set image_size to the (square) image side in pixels"
            )
        rate = self.attrs["control_rate_hz"]
        if not isinstance(rate, (int, float)) or rate <= 0:
            raise DataError(f"episode attr control_rate_hz={rate!r}; it must be a positive number")
