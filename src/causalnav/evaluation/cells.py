"""Closed-loop cells: a task under a weather (in a world chosen per evaluation), and the paper's.

A cell is named ``<task>-<weather>`` with the weather's CLI alias, e.g. ``static-fog``,
``chase-light-rain``, ``static-detour-clear``. ``--cells paper`` is the paper's Table 4 (static:
clear, fog, light rain, heavy rain, occlusion; chase: clear, fog, light rain, heavy rain; hiking:
clear) plus the detour cells, which need vision to get around an obstacle.
"""

from __future__ import annotations

from dataclasses import dataclass

from causalnav.errors import ConfigError, unknown_name


def weather_short_names() -> dict[str, str]:
    """Weather id -> the short name used in cell names (``Fog-v0`` -> ``fog``): the first alias
    it was registered with (the CLI's)."""
    from causalnav.weather.registry import weather_aliases

    short: dict[str, str] = {}
    for alias, wid in weather_aliases().items():  # registration order: the id, then its aliases
        if alias != wid.lower() and wid not in short:
            short[wid] = alias
    return short

#: The paper's Table 4 columns, in its order.
PAPER_CELLS = ("static-clear", "static-fog", "static-light-rain", "static-heavy-rain",
               "occlusion-clear", "chase-clear", "chase-fog", "chase-light-rain",
               "chase-heavy-rain", "hiking-clear")
#: Cells beyond the paper where a blind pilot fails (the static target behind an obstacle).
DETOUR_CELLS = ("static-detour-clear", "static-detour-fog")
CELL_SETS = {"paper": PAPER_CELLS + DETOUR_CELLS, "table4": PAPER_CELLS, "detour": DETOUR_CELLS}

#: Paper Table 4: success rates in percent, n = 50 per cell (forest; the paper does not split by
#: world).
PAPER_SUCCESS: dict[str, dict[str, int]] = {
    model: dict(zip(PAPER_CELLS, row, strict=True)) for model, row in {
        "cnn": (36, 6, 32, 2, 4, 50, 42, 54, 28, 0),
        "lstm": (24, 22, 22, 4, 20, 66, 62, 56, 44, 2),
        "odernn": (18, 10, 18, 2, 24, 52, 42, 62, 44, 4),
        "ctgru": (40, 8, 60, 32, 28, 38, 36, 48, 42, 0),
        "ncp": (48, 40, 52, 60, 32, 78, 52, 84, 54, 30),
    }.items()
}
PAPER_N = 50


@dataclass(frozen=True)
class EvalCell:
    """One closed-loop evaluation cell: ``task`` (a registered task name) under ``weather`` (an
    id), flown in the evaluation's world. (Not a model's recurrent cell.)"""

    task: str
    weather: str

    def __post_init__(self) -> None:
        from causalnav.tasks.protocol import task_names
        from causalnav.weather.registry import resolve_weather_name

        if self.task not in task_names():
            raise unknown_name("task", self.task, task_names())
        object.__setattr__(self, "weather", resolve_weather_name(self.weather))

    @property
    def name(self) -> str:
        return f"{self.task}-{weather_short_names().get(self.weather, self.weather)}"

    @classmethod
    def parse(cls, name: str) -> EvalCell:
        """``"static-fog"`` -> ``EvalCell("static", "Fog-v0")``; ``ConfigError`` for an unknown one."""
        short = weather_short_names()
        for wid, alias in sorted(short.items(), key=lambda kv: -len(kv[1])):
            if name.endswith("-" + alias):
                return cls(name[: -len(alias) - 1], wid)
        raise ConfigError(f"unknown cell {name!r}: write <task>-<weather> with a weather among "
                          f"{', '.join(sorted(short.values()))} (e.g. static-fog), or a set: "
                          f"{', '.join(CELL_SETS)}")


def resolve_cells(items: list[str] | tuple[str, ...]) -> list[EvalCell]:
    """Cell names and set names (``paper``, ``table4``, ``detour``) -> cells, in order, unique."""
    cells: list[EvalCell] = []
    for item in items:
        for name in (CELL_SETS.get(item) or (item,)):
            cell = EvalCell.parse(name)
            if cell not in cells:
                cells.append(cell)
    if not cells:
        raise ConfigError("no cells given: name some (static-clear, chase-fog, ...) or 'paper'")
    return cells
