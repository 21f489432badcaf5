"""`World`: a generated world's geometry, looks and occupancy truth, and how it enters an MjSpec.

A world generator (``forest``, ``neighborhood``) returns a :class:`World`; the simulator calls
:meth:`World.add_to` on its own ``mujoco.MjSpec`` before compiling. Geom groups follow
``docs/architecture.md``: 0 ground, 1 merged static visuals, 3 hidden primitives.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property

import mujoco
import numpy as np

from causalnav.errors import ConfigError
from causalnav.worlds.geometry import MeshPart, merge_parts
from causalnav.worlds.obstacles import Obstacles
from causalnav.worlds.sky import sky_bytes
from causalnav.worlds.spec import WorldSpec
from causalnav.worlds.textures import texture_bytes

#: Prefix of every name (texture, material, mesh, geom, light) a world adds to an MjSpec.
PREFIX = "world_"
GROUND_GROUP, VISUAL_GROUP, HIDDEN_GROUP = 0, 1, 3
SKY_SIZE = 128  # texels per skybox face
GROUND_GRID = 10.0  # metres; MuJoCo draws a plane as a grid of this spacing (fine grids are slow)


@dataclass(frozen=True)
class MaterialDef:
    """A material of the world: a procedural texture (name in ``textures.TEXTURES``) and shading."""

    name: str
    texture: str
    specular: float = 0.05
    shininess: float = 0.1
    rgba: tuple[float, float, float, float] = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class Lighting:
    """Sun, ambient and sky of one world seed (colours are RGB in [0, 1]; ``sun_dir`` is the
    direction the light travels, world frame; ``cloud_cover`` 0 clear .. 1 overcast)."""

    sun_dir: tuple[float, float, float]
    sun_diffuse: tuple[float, float, float]
    sun_specular: tuple[float, float, float]
    ambient: tuple[float, float, float]
    sky_top: tuple[float, float, float]
    sky_horizon: tuple[float, float, float]
    cloud_cover: float = 0.3


@dataclass(frozen=True)
class SceneObject:
    """One visible thing (a tree, a house): its mesh pieces, one per material name."""

    kind: str
    parts: tuple[tuple[str, MeshPart], ...]


@dataclass(frozen=True, eq=False)
class World:
    """A generated world.

    Attributes:
        spec: the :class:`WorldSpec` it was built from.
        objects: visible objects (their meshes are merged per material by :meth:`add_to`).
        obstacles: the hidden collision/ray primitives (group 3), see :class:`Obstacles`.
        materials: materials used by ``objects`` and the ground.
        ground_material: name of the ground's material (tiled every ``ground_tile`` metres).
        ground_tile: metres covered by one repetition of the ground texture.
        lighting: sun and sky.
        bounds: ``(xmin, xmax, ymin, ymax)`` of the flyable area, metres.
    """

    spec: WorldSpec
    objects: tuple[SceneObject, ...]
    obstacles: Obstacles
    materials: tuple[MaterialDef, ...]
    ground_material: str
    ground_tile: float
    lighting: Lighting
    bounds: tuple[float, float, float, float]

    @cached_property
    def max_obstacle_height(self) -> float:
        """Highest point of any hidden primitive, metres above ground (0 if none)."""
        if len(self.obstacles) == 0:
            return 0.0
        return float(self.obstacles.aabb()[1][:, 2].max())

    @property
    def n_triangles(self) -> int:
        """Total visual triangles (ground excluded)."""
        return sum(p.n_triangles for o in self.objects for _, p in o.parts)

    # ------------------------------------------------------------------ occupancy truth
    def occupied(self, points: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Ground truth occupancy.

        Args:
            points: ``(N, 3)`` world-frame positions, metres.
            margin: inflation of every primitive and of the ground, metres (``>= 0``).

        Returns:
            ``(N,)`` bool: inside a hidden primitive inflated by ``margin``, or below
            ``z = margin`` (the ground).
        """
        if margin < 0:
            raise ConfigError(f"occupancy margin must be >= 0 metres, got {margin}")
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ConfigError(f"points must have shape (N, 3), got {pts.shape}")
        return (pts[:, 2] < margin) | self.obstacles.contains(pts, margin)

    def clearance(self, points: np.ndarray, max_distance: float = 10.0) -> np.ndarray:
        """Ground truth distance ``(N,)`` m of world ``points (N, 3)`` to the nearest obstacle
        surface or the ground (negative inside), capped at ``max_distance``."""
        pts = np.asarray(points, dtype=np.float64)
        if pts.ndim != 2 or pts.shape[1] != 3:
            raise ConfigError(f"points must have shape (N, 3), got {pts.shape}")
        return np.minimum(pts[:, 2], self.obstacles.distance(pts, max_distance))

    def sample_free_position(
        self,
        rng: np.random.Generator | int,
        z_range: tuple[float, float] = (1.5, 3.0),
        clearance: float = 1.5,
        *,
        max_tries: int = 4096,
    ) -> np.ndarray:
        """A random ``(3,)`` position inside :attr:`bounds` (inset by ``clearance``) whose
        ``clearance``-ball is free (``occupied(p, margin=clearance)`` is False).

        Raises:
            ConfigError: when none of ``max_tries`` uniform candidates is free.
        """
        lo_z, hi_z = z_range
        if not 0.0 <= lo_z <= hi_z:
            raise ConfigError(f"z_range must satisfy 0 <= low <= high metres, got {z_range}")
        if clearance < 0:
            raise ConfigError(f"clearance must be >= 0 metres, got {clearance}")
        gen = rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)
        xmin, xmax, ymin, ymax = self.bounds
        if xmax - xmin <= 2 * clearance or ymax - ymin <= 2 * clearance:
            raise ConfigError(f"clearance {clearance} m does not fit in the world bounds")
        batch = 256
        for _ in range(max(1, max_tries // batch)):
            cand = np.stack(
                [
                    gen.uniform(xmin + clearance, xmax - clearance, batch),
                    gen.uniform(ymin + clearance, ymax - clearance, batch),
                    gen.uniform(lo_z, hi_z, batch),
                ],
                axis=1,
            )
            free = ~self.occupied(cand, margin=clearance)
            if free.any():
                return cand[int(np.argmax(free))]
        raise ConfigError(
            f"no free start position in world {self.spec.kind!r} seed {self.spec.seed} "
            f"(z in {z_range} m, clearance {clearance} m, {max_tries} tries); "
            "lower density or change seed"
        )

    # ------------------------------------------------------------------ into MuJoCo
    def add_to(self, mjspec: mujoco.MjSpec, merged: bool = True) -> None:
        """Add the world to ``mjspec``: textures, materials, skybox, sun, ground (group 0),
        visual meshes (group 1; when ``merged``, one mesh per material, or per material and tile
        when ``spec.tile_size`` is set; else one per object)
        and the hidden primitives (group 3, named ``world_obstacle_<i>`` in obstacle order).

        Also sets ``mjspec.stat`` (centre/extent of the world) and ``mjspec.visual`` near/far
        planes (5 cm .. 1.5 world sizes), headlight and haze. Names all start with ``world_``.
        """
        self._add_looks(mjspec)
        used = self._add_visuals(mjspec, merged)
        for name in sorted(used | {self.ground_material}):
            self._add_material(mjspec, self._material(name))
        size = self.spec.size
        mjspec.worldbody.add_geom(
            name=f"{PREFIX}ground",
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[size, size, GROUND_GRID],
            material=f"{PREFIX}{self.ground_material}",
            group=GROUND_GROUP,
            contype=1,
            conaffinity=1,
        )
        self._add_hidden(mjspec)

    def _material(self, name: str) -> MaterialDef:
        for m in self.materials:
            if m.name == name:
                return m
        raise KeyError(name)

    def _add_material(self, mjspec: mujoco.MjSpec, mat: MaterialDef) -> None:
        n = self.spec.texture_size
        tex = mjspec.add_texture(
            name=f"{PREFIX}tex_{mat.name}",
            type=mujoco.mjtTexture.mjTEXTURE_2D,
            width=n,
            height=n,
            nchannel=3,
        )
        tex.data = texture_bytes(mat.texture, self.spec.seed, n)
        m = mjspec.add_material(
            name=f"{PREFIX}{mat.name}", specular=mat.specular, shininess=mat.shininess,
            rgba=list(mat.rgba),
        )
        m.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = f"{PREFIX}tex_{mat.name}"
        if mat.name == self.ground_material:
            m.texuniform = True
            m.texrepeat = [1.0 / self.ground_tile, 1.0 / self.ground_tile]

    def _add_looks(self, mjspec: mujoco.MjSpec) -> None:
        lt = self.lighting
        sky = mjspec.add_texture(
            name=f"{PREFIX}sky",
            type=mujoco.mjtTexture.mjTEXTURE_SKYBOX,
            width=SKY_SIZE,
            height=6 * SKY_SIZE,
            nchannel=3,
        )
        sky.data = sky_bytes(self.spec.seed, SKY_SIZE, lt.sky_top, lt.sky_horizon, lt.sun_dir,
                             lt.sun_diffuse, lt.cloud_cover)
        mjspec.worldbody.add_light(
            name=f"{PREFIX}sun",
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
            dir=list(lt.sun_dir),
            pos=[0.0, 0.0, 100.0],
            diffuse=list(lt.sun_diffuse),
            specular=list(lt.sun_specular),
            ambient=list(lt.ambient),
            castshadow=False,
        )
        vis = mjspec.visual
        vis.headlight.ambient = [0.1, 0.1, 0.1]
        vis.headlight.diffuse = [0.15, 0.15, 0.15]
        vis.headlight.specular = [0.0, 0.0, 0.0]
        vis.rgba.haze = [*lt.sky_horizon, 1.0]
        extent = self.spec.size / 2.0
        mjspec.stat.center = [0.0, 0.0, 0.0]
        mjspec.stat.extent = extent
        vis.map.znear = 0.05 / extent
        vis.map.zfar = 1.5 * self.spec.size / extent

    def tile_of(self, obj: SceneObject) -> tuple[int, int] | None:
        """The ``(ix, iy)`` tile (of ``spec.tile_size`` m, counted from the map's corner) holding
        the centre of ``obj``'s bounding box; None when the world is not tiled. A whole object
        goes to one tile, so tiles overlap a little at their borders (their bounding boxes say
        where they really reach)."""
        tile = self.spec.tile_size
        if tile is None:
            return None
        lo = np.min([part.verts[:, :2].min(axis=0) for _, part in obj.parts], axis=0)
        hi = np.max([part.verts[:, :2].max(axis=0) for _, part in obj.parts], axis=0)
        cells = np.floor((0.5 * (lo + hi) + self.spec.size / 2.0) / tile).astype(int)
        last = max(math.ceil(self.spec.size / tile) - 1, 0)
        ix, iy = (min(max(int(c), 0), last) for c in cells)
        return ix, iy

    def _add_visuals(self, mjspec: mujoco.MjSpec, merged: bool) -> set[str]:
        groups: dict[tuple[str, tuple[int, int] | None], list[MeshPart]] = defaultdict(list)
        if merged:
            for obj in self.objects:
                tile = self.tile_of(obj)
                for mat, part in obj.parts:
                    groups[(mat, tile)].append(part)
            meshes = [(_mesh_name(mat, tile), mat, merge_parts(parts))
                      for (mat, tile), parts in sorted(groups.items(), key=lambda kv: (kv[0][0], kv[0][1] or (-1, -1)))]
        else:
            meshes = [
                (f"{PREFIX}mesh_{i}_{k}", mat, part)
                for i, obj in enumerate(self.objects)
                for k, (mat, part) in enumerate(obj.parts)
            ]
        for name, mat, part in meshes:
            _add_mesh_geom(mjspec, name, mat, part)
        return {mat for _, mat, _ in meshes}

    def _add_hidden(self, mjspec: mujoco.MjSpec) -> None:
        obs = self.obstacles
        for i in range(len(obs)):
            mjspec.worldbody.add_geom(
                name=f"{PREFIX}obstacle_{i}",
                type=mujoco.mjtGeom(int(obs.type[i])),
                pos=obs.pos[i].tolist(),
                size=obs.size[i].tolist(),
                quat=obs.quat[i].tolist(),
                group=HIDDEN_GROUP,
                contype=1,
                conaffinity=1,
                rgba=[1.0, 0.0, 1.0, 0.4],
            )


def _mesh_name(material: str, tile: tuple[int, int] | None) -> str:
    """``world_mesh_<material>`` (whole map) or ``world_mesh_<material>_<ix>_<iy>`` (one tile)."""
    return f"{PREFIX}mesh_{material}" if tile is None else f"{PREFIX}mesh_{material}_{tile[0]}_{tile[1]}"


def _add_mesh_geom(mjspec: mujoco.MjSpec, name: str, material: str, part: MeshPart) -> None:
    mesh = mjspec.add_mesh(
        name=name,
        uservert=part.verts.astype(np.float32).ravel().tolist(),
        userface=part.faces.astype(np.int32).ravel().tolist(),
        usertexcoord=part.uv.astype(np.float32).ravel().tolist(),
    )
    mesh.inertia = mujoco.mjtMeshInertia.mjMESH_INERTIA_SHELL
    mjspec.worldbody.add_geom(
        name=f"{name}_geom",
        type=mujoco.mjtGeom.mjGEOM_MESH,
        meshname=name,
        material=f"{PREFIX}{material}",
        group=VISUAL_GROUP,
        contype=0,
        conaffinity=0,
    )


def random_lighting(rng: np.random.Generator, *, warm: float = 0.5) -> Lighting:
    """Sun elevation 25-70 deg, random azimuth, colour from warm to neutral, tinted sky."""
    elev = np.deg2rad(rng.uniform(25.0, 70.0))
    azim = rng.uniform(0.0, 2 * np.pi)
    direction = -np.array([np.cos(elev) * np.cos(azim), np.cos(elev) * np.sin(azim), np.sin(elev)])
    w = float(np.clip(warm + rng.uniform(-0.35, 0.35), 0.0, 1.0))
    sun = np.array([1.0, 1.0 - 0.12 * w, 1.0 - 0.3 * w]) * rng.uniform(0.65, 0.85)
    amb = np.array([0.8 + 0.1 * w, 0.85, 1.0 - 0.1 * w]) * rng.uniform(0.28, 0.38)
    overcast = rng.uniform(0.0, 0.6)
    blue = np.array([0.3, 0.5, 0.85]) + rng.uniform(-0.06, 0.06, 3)
    top = blue * (1 - overcast) + np.array([0.7, 0.72, 0.75]) * overcast
    horizon = np.array([0.85, 0.88, 0.92]) * (1 - 0.3 * w) + np.array([0.95, 0.82, 0.65]) * 0.3 * w

    def t3(a: Sequence[float]) -> tuple[float, float, float]:
        return (float(a[0]), float(a[1]), float(a[2]))

    return Lighting(
        sun_dir=t3(direction),
        sun_diffuse=t3(sun),
        sun_specular=t3(sun * 0.2),
        ambient=t3(amb),
        sky_top=t3(np.clip(top, 0, 1)),
        sky_horizon=t3(np.clip(horizon, 0, 1)),
        cloud_cover=float(np.clip(overcast + rng.uniform(0.0, 0.5), 0.0, 1.0)),
    )
