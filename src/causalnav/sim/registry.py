"""Gymnasium ids of the causalnav envs, and :func:`make_env`, the one way causalnav builds one.

``make_env("forest", task="static", weather="fog", image_size=64, max_steps=600)`` (a world name
or an env id) is ``gymnasium.make("causalnav/Forest-v1", weather=..., intensity=...,
image_size=..., task=..., max_episode_steps=...)``: `TimeLimit` around `WeatherWrapper` around
`CausalNavEnv(world="forest")`. Collection, evaluation and analysis build their envs with it;
:func:`cached_env` keeps one per process for the workers that fly many episodes.
``causalnav/AirSim-v0`` is the same contract on a running Cosys-AirSim (`make_airsim`).
`import causalnav` registers the ids. Importing this module imports gymnasium but neither
mujoco, the envs nor the AirSim client (entry points are strings).
"""

from __future__ import annotations

from collections import OrderedDict
from typing import TYPE_CHECKING, Any

import gymnasium as gym

from causalnav.sim.contract import CONTROL_RATE_HZ

if TYPE_CHECKING:
    from causalnav.sim.contract import Task

__all__ = ["CONTROL_RATE_HZ", "ENV_IDS", "ENV_WORLDS", "MAX_EPISODE_STEPS", "SINGLE_INSTANCE_ENVS",
           "cached_env", "check_workers_for", "close_cached_env", "env_id_for", "make_env", "renders_on_demand"]

#: Episode length of the registered envs: 30 s (the authors' configs) = 600 control steps.
MAX_EPISODE_STEPS = 30 * CONTROL_RATE_HZ
#: Side of the tiles the ``-v1`` worlds merge their static visuals in, m. Chosen by
#: ``benchmarks/sim_throughput.py --tiles`` (render time of culled frames against tile size).
TILE_SIZE = 20.0
#: Registered env id -> world kind.
ENV_WORLDS: dict[str, str] = {
    "causalnav/Forest-v0": "forest",
    "causalnav/Neighborhood-v0": "neighborhood",
    "causalnav/Forest-v1": "forest",
    "causalnav/Neighborhood-v1": "neighborhood",
    "causalnav/AirSim-v0": "airsim",
}
#: The tile size each procedural world version builds its visuals with: ``-v0`` merges each
#: material over the whole map (every dataset recorded before tiles re-renders in it bit for
#: bit), ``-v1`` per material and tile of :data:`TILE_SIZE` m (the same world, obstacles and
#: lidar; a few pixels per frame differ, so it has its own id).
WORLD_TILES: dict[str, float | None] = {
    "causalnav/Forest-v0": None,
    "causalnav/Neighborhood-v0": None,
    "causalnav/Forest-v1": TILE_SIZE,
    "causalnav/Neighborhood-v1": TILE_SIZE,
}
#: The env id a world name stands for on the command line: the newest version of each world.
DEFAULT_ENV_IDS: dict[str, str] = {
    "forest": "causalnav/Forest-v1",
    "neighborhood": "causalnav/Neighborhood-v1",
    "airsim": "causalnav/AirSim-v0",
}
ENV_IDS: tuple[str, ...] = tuple(ENV_WORLDS)
#: Envs backed by one external simulator: one episode at a time (one worker).
SINGLE_INSTANCE_ENVS = frozenset({"causalnav/AirSim-v0"})


def env_id_for(world: str) -> str:
    """The env id of a world name (``forest`` -> ``causalnav/Forest-v1``, the newest version:
    :data:`DEFAULT_ENV_IDS`); an env id passes through; ``ConfigError`` naming the known worlds
    otherwise."""
    by_world = DEFAULT_ENV_IDS
    if world in by_world:
        return by_world[world]
    if world in ENV_WORLDS:
        return world
    from causalnav.errors import ConfigError

    raise ConfigError(f"unknown world {world!r}; known worlds: {', '.join(sorted(by_world))} "
                      f"(env ids: {', '.join(sorted(ENV_WORLDS))})")


def make_env(world: str, *, task: str | Task | None = None, weather: Any = "Clear-v0",
             intensity: float = 1.0, image_size: int = 128, max_steps: int | None = None,
             **kwargs: Any) -> gym.Env[dict[str, Any], Any]:
    """The env of ``world`` (a world name, ``forest``, ``neighborhood``, ``airsim``, or a
    registered env id) with ``task`` (a registered name or a Task object; None: no task), under
    ``weather`` (id, alias or ``Weather`` object) at ``intensity``, rendering ``image_size`` px
    square images and truncated after ``max_steps`` control steps (None: the registered 30 s).

    ``kwargs`` go to the env (``CausalNavEnv`` or ``AirSimConfig`` fields). ``ConfigError`` for
    an unknown world or env id.
    """
    env_id = env_id_for(world)
    register_envs()
    extra: dict[str, Any] = dict(kwargs)
    if max_steps is not None:
        extra["max_episode_steps"] = int(max_steps)
    return gym.make(env_id, weather=weather, intensity=float(intensity), image_size=image_size,
                    task=task, **extra)


#: Envs :func:`cached_env` keeps per process.
CACHED_ENVS = 6
_CACHED: OrderedDict[tuple[Any, ...], gym.Env[dict[str, Any], Any]] = OrderedDict()


def cached_env(world: str, *, task: str | None = None, weather: str = "Clear-v0",
               intensity: float = 1.0, image_size: int = 128,
               max_steps: int | None = None,
               task_options: dict[str, Any] | None = None) -> gym.Env[dict[str, Any], Any]:
    """:func:`make_env` kept for this process: the same arguments give the same env object, so
    a worker flying many episodes builds the renderer once (building costs more than a reset).

    The last :data:`CACHED_ENVS` envs are kept (an evaluation worker flies pilots at several image
    sizes and cells in turn); asking for one more closes the least recently used. Their worlds
    are compiled once for the process (`causalnav.sim.scene.SceneCache`). ``task`` is a
    registered name here (the env's task object is reused across episodes: every task resets
    itself, and the engine tests check that an episode does not depend on those flown before
    it); ``task_options`` change fields of its config (:func:`causalnav.tasks.protocol.make_task`).
    """
    if task is not None and not isinstance(task, str):
        from causalnav.errors import ConfigError

        raise ConfigError(f"cached_env takes a task name, not {task!r}; use make_env for task objects")
    options = tuple(sorted((task_options or {}).items()))
    key = (env_id_for(world), task, str(weather), float(intensity), int(image_size), max_steps, options)
    if key in _CACHED:
        _CACHED.move_to_end(key)
        return _CACHED[key]
    while len(_CACHED) >= CACHED_ENVS:
        _CACHED.popitem(last=False)[1].close()
    made: Any = task
    if task is not None and options:
        from causalnav.tasks.protocol import make_task

        made = make_task(task, dict(options))
    _CACHED[key] = make_env(key[0], task=made, weather=weather, intensity=intensity,
                            image_size=image_size, max_steps=max_steps)
    return _CACHED[key]


def renders_on_demand(world: str) -> bool:
    """Whether the env of ``world`` (a name or env id) can fly without observation frames
    (``camera=False``, or ``env.unwrapped.camera_on = False`` between episodes): the procedural
    MuJoCo worlds can, AirSim cannot."""
    return env_id_for(world) in WORLD_TILES


def close_cached_env() -> None:
    """Close the envs :func:`cached_env` keeps (if any) and drop the process's compiled worlds."""
    from causalnav.sim.scene import clear_shared_worlds

    for env in _CACHED.values():
        env.close()
    _CACHED.clear()
    clear_shared_worlds()


def check_workers_for(env_id: str, workers: int) -> None:
    """``ConfigError`` when several workers would drive one external simulator at once."""
    if env_id in SINGLE_INSTANCE_ENVS and workers > 1:
        from causalnav.errors import ConfigError

        raise ConfigError(f"{env_id} drives one running simulator: fly one episode at a time "
                          f"(--workers 1), not {workers} workers that would share the vehicle")


def _mujoco_env(world: str, weather: Any = "Clear-v0", intensity: float = 1.0, **kwargs: Any) -> gym.Env:
    """`CausalNavEnv(world, **kwargs)` wrapped in `WeatherWrapper(make_weather(weather, intensity))`.

    `weather` is a registered weather id or alias, or a `Weather` object (then `intensity` is unused).
    """
    from causalnav.sim.env import CausalNavEnv
    from causalnav.weather import make_weather
    from causalnav.weather.wrapper import WeatherWrapper

    weather_obj = make_weather(weather, intensity) if isinstance(weather, str) else weather
    env = CausalNavEnv(world=world, **kwargs)
    return WeatherWrapper(env, weather_obj)


def check_world_version(env_id: str, tile_size: float | None) -> None:
    """``ConfigError`` when ``tile_size`` does not fit the world version of ``env_id`` (None,
    whole-map meshes, is ``-v0``; a size in metres is ``-v1``), naming the ids that fit."""
    from causalnav.errors import ConfigError

    tile = WORLD_TILES[env_id]
    if (tile_size is None) != (tile is None):
        versions = [e for e, t in WORLD_TILES.items()
                    if ENV_WORLDS[e] == ENV_WORLDS[env_id] and (t is None) == (tile_size is None)]
        raise ConfigError(f"{env_id} builds its visuals with tile_size={tile!r}, not {tile_size!r}; "
                          f"for tile_size={tile_size!r} use {', '.join(versions)}")


def make_world_version(env_id: str, **kwargs: Any) -> gym.Env:
    """The env of a procedural world version (``causalnav/Forest-v1``, ...): `_mujoco_env` with the
    version's tile size in ``world_kwargs``. A ``tile_size`` given in ``world_kwargs`` must fit the
    version (:func:`check_world_version`)."""
    world_kwargs = dict(kwargs.pop("world_kwargs", None) or {})
    asked = world_kwargs.get("tile_size", WORLD_TILES[env_id])
    check_world_version(env_id, asked)
    world_kwargs["tile_size"] = asked
    return _mujoco_env(ENV_WORLDS[env_id], world_kwargs=world_kwargs, **kwargs)


def make_forest(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Forest-v0`` (visuals merged over the whole map)."""
    return make_world_version("causalnav/Forest-v0", **kwargs)


def make_neighborhood(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Neighborhood-v0`` (visuals merged over the whole map)."""
    return make_world_version("causalnav/Neighborhood-v0", **kwargs)


def make_forest_v1(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Forest-v1`` (visuals merged per tile, culled per frame)."""
    return make_world_version("causalnav/Forest-v1", **kwargs)


def make_neighborhood_v1(**kwargs: Any) -> gym.Env:
    """Entry point of ``causalnav/Neighborhood-v1`` (visuals merged per tile, culled per frame)."""
    return make_world_version("causalnav/Neighborhood-v1", **kwargs)


def make_airsim(weather: Any = "Clear-v0", intensity: float = 1.0, image_size: int = 128, task: Any = None,
                render_mode: str | None = None, **config: Any) -> gym.Env:
    """Entry point of ``causalnav/AirSim-v0``: `AirSimEnv` on the Cosys-AirSim at ``address``.

    ``config`` holds `AirSimConfig` fields, over those of the JSON file named by
    ``$CAUSALNAV_AIRSIM_CONFIG`` (so the CLI reaches a custom map: asset names, bounds, ...);
    ``address`` defaults to ``$CAUSALNAV_AIRSIM_ADDRESS``, else ``127.0.0.1:41451``. With
    ``weather_mode="simulator"`` (default) the weather is the simulator's own; with
    ``"postprocess"`` the simulator stays clear and `WeatherWrapper` applies causalnav's weather to
    the frames. Without the ``cosysairsim`` client installed this raises
    ``ConfigError`` saying what to install.
    """
    import os

    from causalnav.sim.airsim.client import ADDRESS_ENV, DEFAULT_ADDRESS, import_client

    import_client()  # say what to install before anything else
    from causalnav.sim.airsim.config import CONFIG_ENV, AirSimConfig, config_file
    from causalnav.sim.airsim.env import AirSimEnv

    config = {**config_file(os.environ.get(CONFIG_ENV)), **config}
    config.setdefault("address", os.environ.get(ADDRESS_ENV) or DEFAULT_ADDRESS)
    cfg = AirSimConfig.from_dict(config)
    if cfg.weather_mode == "simulator":
        if not isinstance(weather, str):
            from causalnav.errors import ConfigError

            raise ConfigError("weather_mode='simulator' takes a weather id or alias, not a Weather object")
        return AirSimEnv(image_size=image_size, task=task, config=cfg, sim_weather=weather,
                         sim_weather_intensity=intensity, render_mode=render_mode)
    from causalnav.weather import make_weather
    from causalnav.weather.wrapper import WeatherWrapper

    weather_obj = make_weather(weather, intensity) if isinstance(weather, str) else weather
    return WeatherWrapper(AirSimEnv(image_size=image_size, task=task, config=cfg, render_mode=render_mode),
                          weather_obj)


def register_envs() -> None:
    """Register the causalnav ids with gymnasium (idempotent).

    ``-v0`` worlds stay first-class (every dataset recorded before tiles re-renders in them), so
    gymnasium's "out of date, consider v1" warning for them is silenced.
    """
    import warnings

    warnings.filterwarnings("ignore", message=r".*The environment causalnav/\w+-v0 is out of date")
    for env_id, entry in (("causalnav/Forest-v0", "make_forest"), ("causalnav/Neighborhood-v0", "make_neighborhood"),
                          ("causalnav/Forest-v1", "make_forest_v1"),
                          ("causalnav/Neighborhood-v1", "make_neighborhood_v1"),
                          ("causalnav/AirSim-v0", "make_airsim")):
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=f"causalnav.sim.registry:{entry}",
                         max_episode_steps=MAX_EPISODE_STEPS)


register_envs()
