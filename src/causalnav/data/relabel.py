"""Labels computed into an existing dataset from its stored simulator states: ``data relabel``.

The avoid label (:mod:`causalnav.expert.avoid`) needs the camera's depth of every record, which
a dataset does not store but can re-render: every episode stores ``qpos``, ``qvel`` and
``mocap_pos`` per record with its env id, image size, episode seed and world seed.
:func:`relabel` rebuilds each episode's world, restores each record's state, renders its depth
and computes the label, without collecting again. The labels are written beside the episodes,
never into them (an episode's arrays and SHA-256 stay what was recorded)::

    DATASET/
      relabel/avoid/config.json   {"label": "avoid", "config": AvoidConfig fields, code_version}
      relabel/avoid/000042/       Zarr v3 group per episode, attrs {"source_checksum": the
        label/ kind/              episode's SHA-256, "counts": records per kind, ...}:
                                  label float32 (T, 3), kind int8 (T,) (codes of avoid.KINDS)
      relabel/avoid/.partial/     groups being written (never read; removed on the next run)

Writing follows the store's conventions (:mod:`causalnav.data.store`): a group is written under
``.partial/`` and renamed into place in one ``os.rename``; chunks carry a CRC32C. A run resumes
episode by episode: a group whose ``source_checksum`` is the episode's is kept, any other
(an episode collected again since) is written anew. Readers (:func:`read_relabelled`) raise a
:class:`~causalnav.errors.DataError` with the command to run when an episode is not relabelled.
"""

from __future__ import annotations

import json
import os
import shutil
import uuid
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import zarr
from numpy.typing import NDArray
from zarr.codecs import BloscCodec, Crc32cCodec

from causalnav.data.schema import MOCAP_POS, POSITION, QPOS, QUATERNION, QVEL, TARGET
from causalnav.data.store import make_partial_dir
from causalnav.errors import ConfigError, DataError
from causalnav.files import write_atomic
from causalnav.geometry import quaternion_yaw

if TYPE_CHECKING:
    from causalnav.data.reader import Dataset
    from causalnav.expert.avoid import AvoidConfig

__all__ = ["RELABEL_KINDS", "RelabelSummary", "check_rerenderable", "is_relabelled", "read_relabelled",
           "recorded_world_kwargs", "relabel", "relabel_command", "relabel_dir"]

#: The labels ``data relabel`` computes.
RELABEL_KINDS = ("avoid",)
RELABEL_DIR = "relabel"
PARTIAL_DIR = ".partial"
CONFIG_FILE = "config.json"
#: The episode attributes a re-render needs (beside the state arrays).
RENDER_ATTRS = ("env_id", "image_size", "episode_seed", "world_seed")
STATE_ARRAYS = (QPOS, QVEL, MOCAP_POS)


def relabel_dir(root: str | os.PathLike[str], label: str) -> Path:
    """The folder of ``label``'s relabelled episodes in dataset ``root``."""
    return Path(root) / RELABEL_DIR / _check_kind(label)


def relabel_command(root: str | os.PathLike[str], label: str) -> str:
    """The command that relabels dataset ``root`` with ``label``."""
    return f"causalnav data relabel {root} --label {label}"


def recorded_world_kwargs(attrs: dict[str, Any], where: str) -> dict[str, Any]:
    """``{"world_kwargs": ...}`` for ``gym.make(attrs["env_id"], ...)``: the recorded world's
    size, density, texture size and tile size, so the episode's world is rebuilt as it was
    recorded (datasets from before tiles have no ``tile_size``: whole-map meshes, the ``-v0``
    worlds). ``DataError`` naming both when the recorded tiles do not fit the recorded env id's
    world version (``-v0`` merges over the whole map, ``-v1`` per tile)."""
    from causalnav.errors import ConfigError
    from causalnav.sim.registry import WORLD_TILES, check_world_version

    world = attrs.get("world")
    env_id = str(attrs.get("env_id"))
    if not isinstance(world, dict) or env_id not in WORLD_TILES:
        return {}
    kwargs = {k: v for k, v in world.items() if k not in ("kind", "seed")}
    tile = kwargs.get("tile_size")
    try:
        check_world_version(env_id, tile)
    except ConfigError as err:
        raise DataError(f"{where} was recorded with world tile_size={tile!r} and env id {env_id!r}, "
                        f"which do not fit ({err}): the dataset's attributes were changed by hand, "
                        "or it was written by another causalnav") from err
    return {"world_kwargs": kwargs}


def _check_kind(label: str) -> str:
    if label not in RELABEL_KINDS:
        raise ConfigError(f"label {label!r} is not computed by `data relabel`; use one of "
                          f"{', '.join(RELABEL_KINDS)}")
    return label


def check_rerenderable(dataset: Dataset) -> None:
    """``DataError`` naming what is missing when an episode of ``dataset`` lacks what a
    re-render of its depth needs: the attributes :data:`RENDER_ATTRS`, a registered procedural
    env (a world seed) and non-empty state arrays (``qpos``, ``qvel``, ``mocap_pos``)."""
    from causalnav.sim.registry import ENV_WORLDS

    for entry in dataset.entries:
        attrs = dataset.attrs(entry.slot)
        where = f"{dataset.root} episode {entry.name}"
        missing = [k for k in RENDER_ATTRS if k not in attrs]
        if missing:
            raise DataError(f"{where} lacks the attributes {missing} that re-render its depth; "
                            "collect it again with this causalnav")
        if attrs["world_seed"] is None or str(attrs["env_id"]) not in ENV_WORLDS:
            raise DataError(f"{where} was recorded in env {attrs['env_id']!r} without a procedural "
                            "world (world_seed None or an env this causalnav does not register): "
                            "its depth cannot be re-rendered from the stored states; relabel data "
                            "collected in the MuJoCo worlds (forest, neighborhood)")
        names = dataset.array_names(entry.slot)
        meta = attrs.get("causalnav_episode", {}).get("arrays", {})
        empty = [n for n in STATE_ARRAYS if n not in names or (meta.get(n) and 0 in meta[n][1][1:])]
        if empty:
            raise DataError(f"{where} holds no simulator state {empty} (the qpos, qvel and "
                            "mocap_pos arrays that re-render its depth); collect it again")


@dataclass(frozen=True)
class RelabelSummary:
    """What a :func:`relabel` run did: episodes ``written`` and ``kept`` (already relabelled),
    records per label kind over the whole dataset, and the folder."""

    label: str
    folder: Path
    written: int
    kept: int
    counts: dict[str, int]

    @property
    def records(self) -> int:
        return sum(self.counts.values())


class _EpisodeRenderer:
    """Depth and camera pose of recorded states: one env per (env id, image size), reset to an
    episode's world (as :class:`causalnav.analysis.rerender.Rerenderer` does)."""

    def __init__(self) -> None:
        self._envs: dict[tuple[str, int], Any] = {}

    def env_for(self, dataset: Dataset, slot: int) -> Any:
        from causalnav.sim.registry import make_env

        attrs = dataset.attrs(slot)
        key = (str(attrs["env_id"]), int(attrs["image_size"]))
        if key not in self._envs:
            self._envs[key] = make_env(key[0], image_size=key[1],
                                       **recorded_world_kwargs(attrs, f"{dataset.root} episode {slot}"))
        env = self._envs[key]
        env.reset(seed=int(attrs["episode_seed"]), options={"world_seed": int(attrs["world_seed"])})
        size = (attrs.get("task_config") or {}).get("target_size")
        if size is not None:
            env.unwrapped.set_marker_size(0, float(size))
        return env.unwrapped

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


def avoid_episode(dataset: Dataset, slot: int, config: AvoidConfig,
                  renderer: _EpisodeRenderer) -> tuple[NDArray[np.float32], NDArray[np.int8]]:
    """The avoid labels ``float32 (T, 3)`` and kinds ``int8 (T,)`` of episode ``slot``, each
    from its record's re-rendered depth (rendered only where the target is in view)."""
    from causalnav.expert.avoid import avoid_label

    env = renderer.env_for(dataset, slot)
    state = {name: dataset.read(slot, name) for name in STATE_ARRAYS}
    position, target = dataset.read(slot, POSITION), dataset.read(slot, TARGET)
    yaw = quaternion_yaw(dataset.read(slot, QUATERNION))
    size = (dataset.attrs(slot).get("task_config") or {}).get("target_size")
    intrinsics = env.camera.intrinsics()
    labels = np.empty((len(position), 3), np.float32)
    kinds = np.empty(len(position), np.int8)
    for i in range(len(position)):
        env.restore_sim_state({name: values[i] for name, values in state.items()})
        cam_pos, cam_rot = env.camera_pose()
        out = avoid_label(lambda: env.render_frame().depth, intrinsics, cam_pos, cam_rot, position[i], float(yaw[i]), target[i],
                          config, target_size=size)
        labels[i], kinds[i] = out.label, out.kind
    return labels, kinds


def _compressors() -> list[Any]:
    return [BloscCodec(cname="zstd", clevel=5, shuffle="shuffle"), Crc32cCodec()]


def _write_group(folder: Path, name: str, arrays: dict[str, np.ndarray], attrs: dict[str, Any]) -> None:
    tmp = folder / PARTIAL_DIR / f"{name}-{os.getpid()}-{uuid.uuid4().hex[:8]}"
    make_partial_dir(tmp)
    group = zarr.open_group(str(tmp), mode="w-", zarr_format=3, attributes=attrs)
    for key, data in arrays.items():
        arr = group.create_array(key, shape=data.shape, dtype=data.dtype, chunks=data.shape or (1,),
                                 compressors=_compressors(), config={"write_empty_chunks": True})
        if data.size:
            arr[...] = data
    final = folder / name
    if final.exists():  # stale (another source checksum): replaced
        shutil.rmtree(final)
    os.rename(tmp, final)


def _group_attrs(folder: Path, name: str) -> dict[str, Any] | None:
    try:
        return dict(json.loads((folder / name / "zarr.json").read_text())["attributes"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _check_config(folder: Path, label: str, config: dict[str, Any]) -> None:
    """Write the label's ``config.json``, or check the stored one is the same."""
    from causalnav import code_version

    path = folder / CONFIG_FILE
    if path.is_file():
        stored = json.loads(path.read_text())
        if stored.get("config") != config:
            diffs = sorted(k for k in set(config) | set(stored.get("config", {}))
                           if stored.get("config", {}).get(k) != config.get(k))
            raise ConfigError(f"{folder} holds {label} labels made with other settings ({', '.join(diffs)}); "
                              f"remove {folder} to relabel with these, or rerun with the stored ones")
        return
    folder.mkdir(parents=True, exist_ok=True)
    write_atomic(path, json.dumps({"label": label, "config": config, "code_version": code_version()},
                                  indent=1))


def relabel(root: str | os.PathLike[str], label: str = "avoid", config: AvoidConfig | None = None,
            progress: Callable[[int, int], None] | None = None) -> RelabelSummary:
    """Compute ``label`` for every readable episode of dataset ``root`` from its stored states
    and write it beside the episodes (see the module docstring); resumes episode by episode.

    ``progress(done, total)`` is called after each episode. ``DataError`` when the dataset
    cannot be re-rendered (:func:`check_rerenderable`), ``ConfigError`` when it holds the
    label made with other settings.
    """
    from causalnav.data.reader import open_dataset
    from causalnav.expert.avoid import KINDS, AvoidConfig

    folder = relabel_dir(root, label)
    config = config or AvoidConfig()
    dataset = open_dataset(root)
    if not dataset.entries:
        raise DataError(f"{root} holds no readable episode to relabel; collect one with `causalnav collect`")
    check_rerenderable(dataset)
    _check_config(folder, label, config.to_dict())
    shutil.rmtree(folder / PARTIAL_DIR, ignore_errors=True)
    renderer = _EpisodeRenderer()
    written = kept = 0
    counts = dict.fromkeys(KINDS, 0)
    try:
        for done, entry in enumerate(dataset.entries, start=1):
            attrs = _group_attrs(folder, entry.name)
            if attrs is not None and attrs.get("source_checksum") == entry.checksum:
                kept += 1
                stored = attrs.get("counts", {})
            else:
                labels, kinds = avoid_episode(dataset, entry.slot, config, renderer)
                stored = {k: int((kinds == code).sum()) for code, k in enumerate(KINDS)}
                _write_group(folder, entry.name, {"label": labels, "kind": kinds},
                             {"label": label, "slot": entry.slot, "source_checksum": entry.checksum,
                              "length": entry.length, "counts": stored})
                written += 1
            for k in KINDS:
                counts[k] += int(stored.get(k, 0))
            if progress is not None:
                progress(done, len(dataset.entries))
    finally:
        renderer.close()
        try:
            (folder / PARTIAL_DIR).rmdir()
        except OSError:
            pass
    return RelabelSummary(label, folder, written, kept, counts)


def is_relabelled(dataset: Dataset, slot: int, label: str = "avoid") -> bool:
    """Whether episode ``slot`` holds ``label`` computed from its current recording."""
    attrs = _group_attrs(relabel_dir(dataset.root, label), dataset.entry(slot).name)
    return attrs is not None and attrs.get("source_checksum") == dataset.entry(slot).checksum


def read_relabelled(dataset: Dataset, slot: int, label: str = "avoid") -> tuple[NDArray[np.float32], NDArray[np.int8]]:
    """The relabelled ``label`` of episode ``slot``: ``float32 (T, 3)`` unit directions in the
    heading frame (NaN where there is none) and the ``int8 (T,)`` kind codes.

    ``DataError`` with the command to run when the episode is not relabelled, or was relabelled
    before it was collected again (another SHA-256), or its labels cannot be decoded."""
    entry = dataset.entry(slot)
    folder = relabel_dir(dataset.root, label)
    attrs = _group_attrs(folder, entry.name)
    where = f"episode {entry.name} of {dataset.root}"
    if attrs is None:
        raise DataError(f"{where} has no {label} labels yet; compute them from the stored states "
                        f"with `{relabel_command(dataset.root, label)}`")
    if attrs.get("source_checksum") != entry.checksum:
        raise DataError(f"the {label} labels of {where} were computed from another recording of it; "
                        f"rerun `{relabel_command(dataset.root, label)}` to recompute them")
    try:
        labels = np.asarray(zarr.open_array(str(folder / entry.name / "label"), mode="r", zarr_format=3)[...])
        kinds = np.asarray(zarr.open_array(str(folder / entry.name / "kind"), mode="r", zarr_format=3)[...])
    except Exception as err:  # any codec/IO failure means the stored chunk is damaged
        raise DataError(f"{folder / entry.name} cannot be decoded ({type(err).__name__}: {err}); remove "
                        f"it and rerun `{relabel_command(dataset.root, label)}`") from err
    if labels.shape != (entry.length, 3) or kinds.shape != (entry.length,):
        raise DataError(f"{folder / entry.name} holds {labels.shape} labels for {entry.length} records; "
                        f"remove it and rerun `{relabel_command(dataset.root, label)}`")
    return labels.astype(np.float32), kinds.astype(np.int8)
