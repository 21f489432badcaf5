"""The stage rules, read from the source: who may import whom.

Every ``import``/``from ... import`` counts, at module level, inside a function or under
``TYPE_CHECKING``, and so does any string literal naming a causalnav module
(``importlib.import_module("causalnav.x")``, ``"module:function"`` paths, entry points).

:data:`RULES` is the one statement of the rules; docs/architecture.md ("Who imports whom")
prints the same table, and :func:`test_the_architecture_page_states_exactly_these_rules` keeps
the two equal. Every package and every top-level module under ``src/causalnav`` has a row.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src" / "causalnav"
ARCHITECTURE = ROOT / "docs" / "architecture.md"
MODULE_NAME = re.compile(r"^causalnav(\.[A-Za-z_][A-Za-z0-9_]*)+")

#: Top-level modules every stage may import; they import no stage (only each other).
SHARED = ("errors", "geometry", "files", "parallel", "_version")
#: In a row's "may import": every stage in a row above it (the rows are in pipeline order).
ANY_ABOVE = "any stage above"
LIGHTNING = ("lightning", "pytorch_lightning")

#: unit -> (the causalnav units, or ``unit.module`` prefixes, it may import besides the shared
#: modules and the package root; third-party packages it never imports). In pipeline order.
RULES: dict[str, tuple[tuple[str, ...] | str, tuple[str, ...]]] = {
    **{name: ((), ()) for name in SHARED},
    "worlds": ((), ()),
    "weather": ((), ()),
    "planning": ((), ()),
    "tasks": (("planning", "sim.contract"), ()),
    "sim": (("worlds", "weather", "tasks.protocol"), ()),
    "expert": (("planning", "tasks", "sim.contract", "data.schema"), ()),
    "data": (("worlds", "weather", "planning", "sim", "tasks", "expert"), ()),
    "models": ((), LIGHTNING),
    "pilots": (("sim.contract", "tasks", "expert", "models"), LIGHTNING),
    "training": (("data", "models"), ()),
    "evaluation": (("worlds", "weather", "planning", "sim", "tasks", "expert", "data", "models", "pilots"),
                   LIGHTNING),
    "analysis": (("worlds", "weather", "planning", "sim", "tasks", "expert", "data", "models", "pilots"),
                 LIGHTNING),
    "dagger": (("sim", "tasks", "expert", "data", "models", "pilots", "training", "evaluation"), LIGHTNING),
    "report": (ANY_ABOVE, ()),
    "reproduce": (ANY_ABOVE, ()),
    "cli": (ANY_ABOVE, ()),
    "__main__": (("cli",), ()),
    "__init__": (("sim",), ()),
}


def units() -> set[str]:
    """Every package (a stage) and top-level module under ``src/causalnav``."""
    packages = {p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file()}
    return packages | {p.stem for p in SRC.glob("*.py")}


def allowed(unit: str) -> set[str]:
    """What ``unit`` may import besides the shared modules and the package root."""
    order = list(RULES)
    may, _ = RULES[unit]
    if may == ANY_ABOVE:
        return {u for u in order[: order.index(unit)] if u not in SHARED}
    return set(may)


def files_of(unit: str) -> list[Path]:
    return sorted((SRC / unit).rglob("*.py")) if (SRC / unit).is_dir() else [SRC / f"{unit}.py"]


def imports_of(path: Path) -> set[str]:
    """Every module a file imports or names in a string (absolute names)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    found: set[str] = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            found.add(node.module)
            found |= {f"{node.module}.{alias.name}" for alias in node.names}
        elif isinstance(node, ast.Constant) and isinstance(node.value, str):
            match = MODULE_NAME.match(node.value.strip())
            if match:
                found.add(match.group(0))
    return found


def file_violations(path: Path, unit: str) -> list[str]:
    """The names ``path`` (a file of ``unit``) imports that ``unit``'s row does not allow."""
    known = units()
    may = allowed(unit)
    never = set(RULES[unit][1])
    bad = []
    for name in sorted(imports_of(path)):
        parts = name.split(".")
        if parts[0] in never:
            bad.append(name)
        if parts[0] != "causalnav" or len(parts) < 2:
            continue
        target = parts[1]
        if target == unit or target in SHARED or target not in known:
            continue  # itself, a shared module, or a name of the package root (code_version)
        # `from causalnav.tasks.protocol import Task` also names causalnav.tasks.protocol.Task
        if not any(".".join(parts[1:k]) in may for k in range(2, len(parts) + 1)):
            bad.append(name)
    return bad


def violations(unit: str) -> list[str]:
    """``"<file> imports <name>"`` for each import of ``unit`` that its row does not allow."""
    return [f"{path.relative_to(SRC)} imports {name}"
            for path in files_of(unit) for name in file_violations(path, unit)]


def test_every_stage_and_top_level_module_has_a_rule() -> None:
    assert units() == set(RULES)


@pytest.mark.parametrize("unit", list(RULES))
def test_stage_imports_only_what_it_may(unit: str) -> None:
    assert violations(unit) == []


def test_the_rules_name_only_real_stages_and_modules() -> None:
    for unit in RULES:
        for name in allowed(unit):
            head, _, rest = name.partition(".")
            assert head in RULES, (unit, name)
            assert not rest or (SRC / head / f"{rest.replace('.', '/')}.py").is_file(), (unit, name)


def documented_rules() -> dict[str, tuple[tuple[str, ...] | str, tuple[str, ...]]]:
    """The table of docs/architecture.md's "Who imports whom" section, as :data:`RULES` holds it:
    column 1 the unit(s) in backticks, column 2 what they may import (backticked names, ``—``
    for none, or ``any stage above``), column 3 the third-party packages they never import."""
    text = ARCHITECTURE.read_text()
    section = text.split("## Who imports whom", 1)[1].split("\n## ", 1)[0]
    rows = [line for line in section.splitlines() if line.startswith("|")][2:]  # header, rule
    table: dict[str, tuple[tuple[str, ...] | str, tuple[str, ...]]] = {}
    for row in rows:
        names, may, never = (cell.strip() for cell in row.strip().strip("|").split("|"))
        rule = (ANY_ABOVE if may == ANY_ABOVE else tuple(re.findall(r"`([^`]+)`", may)),
                tuple(re.findall(r"`([^`]+)`", never)))
        for name in re.findall(r"`([^`]+)`", names):
            table[name] = rule
    return table


def test_the_architecture_page_states_exactly_these_rules() -> None:
    documented = documented_rules()
    assert list(documented) == list(RULES)  # the same rows, in the same (pipeline) order
    for unit, (may, never) in RULES.items():
        doc_may, doc_never = documented[unit]
        assert (doc_may if isinstance(doc_may, str) else set(doc_may)) == (
            may if isinstance(may, str) else set(may)), unit
        assert set(doc_never) == set(never), unit


def test_the_checker_sees_function_level_imports_and_importlib_strings(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import importlib\n"
        "def f():\n"
        "    from causalnav.training import train\n"
        "    return importlib.import_module('causalnav.expert.tasks')\n"
    )
    assert {"causalnav.training", "causalnav.expert.tasks"} <= imports_of(probe)


def test_the_checker_flags_what_a_row_does_not_allow(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "from typing import TYPE_CHECKING\n"
        "import lightning.pytorch as pl\n"
        "from causalnav import code_version\n"
        "from causalnav.errors import ConfigError\n"
        "from causalnav.files import write_atomic\n"
        "from causalnav.tasks.protocol import Task\n"
        "from causalnav.tasks.rollout import rollout\n"
        "if TYPE_CHECKING:\n"
        "    from causalnav.training.config import TrainConfig\n"
        "FLY = 'causalnav.data.record:fly_expert_episode'\n"
    )
    assert set(file_violations(probe, "sim")) == {
        "causalnav.tasks.rollout", "causalnav.tasks.rollout.rollout", "causalnav.training.config",
        "causalnav.training.config.TrainConfig", "causalnav.data.record"}
    assert "lightning.pytorch" in file_violations(probe, "models")
    assert "lightning.pytorch" not in file_violations(probe, "training")
    assert file_violations(probe, "cli") == []
    assert allowed("report") >= {"evaluation", "analysis", "training", "data"}
    assert "reproduce" not in allowed("report") and "cli" not in allowed("reproduce")


def test_models_and_a_loaded_run_do_not_import_lightning() -> None:
    import subprocess
    import sys

    code = ("import sys, causalnav.models, causalnav.models.run; "
            "print(any(m.split('.')[0] in ('lightning', 'pytorch_lightning') for m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"

