"""Out-of-distribution flights (Chahine et al. 2023): cells that name the world they are flown in.

A cell is flown in the evaluation's world (``--world``); ``<cell>@<world>`` names another, e.g.
``static-clear@neighborhood``: the forest-trained runs flown in the neighborhood. The set
``ood`` (:data:`OOD_CELLS`) is the follow-up paper's experiment on our worlds and weathers,
for static models trained in the forest in clear weather:

- new scenery: ``static-clear@neighborhood``;
- image perturbations never trained on: ``static-dusk``, ``static-snow``, ``static-noise``,
  ``static-motion-blur``;
- a range test: ``static-far-clear`` (targets 25-40 m away, :mod:`causalnav.tasks.far`;
  trained at 8-24 m).

``causalnav evaluate --cells ood`` and a preset's ``[evaluate] ood = ["ood"]`` fly them;
:func:`cells_by_world` splits a list of names (cells, sets, ``@world`` suffixes) into the cells
of each world, one :class:`~causalnav.evaluation.config.EvalConfig` per world. The table is
:mod:`causalnav.evaluation.ood_table`.
"""

from __future__ import annotations

from collections.abc import Sequence

from causalnav.errors import ConfigError

#: The out-of-distribution cells of static models trained in the forest in clear weather.
OOD_CELLS = ("static-clear@neighborhood", "static-dusk", "static-snow", "static-noise",
             "static-motion-blur", "static-far-clear")
#: The reference cell those are compared with (flown in the training world).
REFERENCE_CELL = "static-clear"
OOD_SETS = {"ood": (REFERENCE_CELL, *OOD_CELLS)}


def split_world(name: str) -> tuple[str, str | None]:
    """``"static-clear@neighborhood"`` -> ``("static-clear", "neighborhood")``; no ``@``: the
    world is None (the evaluation's own). ``ConfigError`` for an unknown world."""
    cell, at, world = name.partition("@")
    if not at:
        return name, None
    from causalnav.sim.registry import ENV_WORLDS, env_id_for

    if not cell or not world:
        raise ConfigError(f"cell {name!r}: write <task>-<weather>@<world>, e.g. static-clear@neighborhood")
    try:
        env_id_for(world)
    except ConfigError:
        raise ConfigError(f"cell {name!r} names an unknown world {world!r}; known: "
                          f"{', '.join(sorted(set(ENV_WORLDS.values())))}") from None
    return cell, world


def cells_by_world(items: Sequence[str], world: str) -> dict[str, tuple[str, ...]]:
    """World -> the cell names (or sets) to fly there, in order: ``items`` are cell names, sets
    (``paper``, ``ood``, ...) and ``<cell>@<world>``; a name without ``@`` goes to ``world``.
    Every cell is checked (``ConfigError`` names an unknown one)."""
    from causalnav.evaluation.cells import resolve_cells

    out: dict[str, list[str]] = {}
    for item in items:
        for name in OOD_SETS.get(item, (item,)):
            cell, where = split_world(name)
            resolve_cells([cell])
            names = out.setdefault(where or world, [])
            if cell not in names:
                names.append(cell)
    if not out:
        raise ConfigError("no cells given: name some (static-clear, static-dusk@neighborhood, ...) or a set: ood")
    return {w: tuple(c) for w, c in out.items()}
