"""`WorldSpec`: everything that determines a procedural world (kind, seed, size, density).

The same spec always builds the same world, byte for byte. Specs are stored in datasets
through :meth:`WorldSpec.to_dict` / :meth:`WorldSpec.from_dict`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass
from typing import Any

from causalnav.errors import ConfigError, check_fields, unknown_name

MIN_SIZE = 120.0
MAX_SIZE = 1000.0
MAX_DENSITY = 3.0
TEXTURE_SIZES = (64, 128, 256, 512)


@dataclass(frozen=True)
class WorldSpec:
    """A procedural world.

    Attributes:
        kind: registered world kind (see ``causalnav.worlds.WORLD_KINDS``), e.g. ``"forest"``.
        seed: non-negative integer; every random choice of the world derives from it.
        size: side of the square world in metres (``>= 120``); the world spans
            ``[-size/2, size/2]`` in x and y.
        density: multiplier on the number of obstacles per square metre, in ``(0, 3]``
            (1 = the default look; lower for easier flights).
        texture_size: side of every procedural texture in pixels (64, 128, 256 or 512).
        tile_size: side in metres of the square tiles the static visuals are merged in (one mesh
            per material per tile, so the camera can leave out tiles it does not see), in
            ``(0, size]``; None merges each material over the whole map in one mesh (the
            ``-v0`` worlds). It changes how the visuals are cut into meshes, never the world:
            obstacles, occupancy and lidar are the same for every tile size. Frames differ from
            the whole-map meshes in a few pixels (MuJoCo re-centres every mesh on its own
            inertial frame, so float32 vertices round differently): the tiled worlds carry their
            own version id (``Forest-v1``).
    """

    kind: str
    seed: int
    size: float = 140.0
    density: float = 1.0
    texture_size: int = 256
    tile_size: float | None = None

    def __post_init__(self) -> None:
        from causalnav.worlds.registry import WORLD_KINDS

        if self.kind not in WORLD_KINDS:
            raise unknown_name("world kind", self.kind, WORLD_KINDS)
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral):
            raise ConfigError(f"world seed must be an int, got {self.seed!r}")
        object.__setattr__(self, "seed", int(self.seed))
        if not 0 <= self.seed < 2**63:
            raise ConfigError(f"world seed must be in [0, 2**63), got {self.seed}")
        if not _is_number(self.size) or not MIN_SIZE <= self.size <= MAX_SIZE:
            raise ConfigError(
                f"world size must be a number of metres in [{MIN_SIZE:g}, {MAX_SIZE:g}], "
                f"got {self.size!r}; use at least {MIN_SIZE:g} m"
            )
        if not _is_number(self.density) or not 0.0 < self.density <= MAX_DENSITY:
            raise ConfigError(
                f"world density must be in (0, {MAX_DENSITY:g}] (1 = default), got {self.density!r}"
            )
        if self.texture_size not in TEXTURE_SIZES:
            raise ConfigError(
                f"texture_size must be one of {TEXTURE_SIZES}, got {self.texture_size!r}"
            )
        object.__setattr__(self, "texture_size", int(self.texture_size))
        if self.tile_size is not None:
            if not _is_number(self.tile_size) or not 0.0 < self.tile_size <= self.size:
                raise ConfigError(
                    f"tile_size must be a number of metres in (0, {self.size:g}] (the world size), "
                    f"or None for one mesh per material over the whole map; got {self.tile_size!r}"
                )
            object.__setattr__(self, "tile_size", float(self.tile_size))
        object.__setattr__(self, "size", float(self.size))
        object.__setattr__(self, "density", float(self.density))

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; ``WorldSpec.from_dict(spec.to_dict()) == spec``."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> WorldSpec:
        """Inverse of :meth:`to_dict`; unknown keys raise ``ConfigError``."""
        check_fields(cls, d)
        if "kind" not in d or "seed" not in d:
            raise ConfigError(f"a WorldSpec dict needs 'kind' and 'seed', got keys {sorted(d)}")
        return cls(**d)


def _is_number(x: object) -> bool:
    return isinstance(x, numbers.Real) and not isinstance(x, bool) and math.isfinite(x)
