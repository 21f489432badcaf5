"""The stage rules, read from the source: who may import whom.

Every ``import``/``from ... import`` counts, at module level or inside a function, and so does
any string literal naming a causalnav module (``importlib.import_module("causalnav.x")``,
``"module:function"`` paths, entry points). The shared modules (``errors``, ``geometry``,
``_version``) and the package root may be used by every stage.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src" / "causalnav"
SHARED = {"errors", "geometry", "parallel", "_version", "__main__", "__init__"}
STAGES = sorted(p.name for p in SRC.iterdir() if p.is_dir() and (p / "__init__.py").is_file())
MODULE_NAME = re.compile(r"^causalnav(\.[A-Za-z_][A-Za-z0-9_]*)+")

#: stage -> (allowed causalnav modules by prefix, forbidden third-party top-level packages)
RULES: dict[str, tuple[set[str], set[str]]] = {
    "worlds": (set(), set()),
    "weather": (set(), set()),
    "planning": (set(), set()),
    "sim": ({"worlds", "weather", "tasks.protocol"}, set()),
    # tasks type their env with the contract (sim.contract: numpy only), nothing else of sim
    "tasks": ({"planning", "sim.contract"}, set()),
    "models": (set(), {"lightning", "pytorch_lightning"}),
    "expert": ({"planning", "tasks", "sim.contract"}, set()),
    "data": ({"sim", "tasks", "expert", "weather", "worlds"}, set()),
    # the learner as a pilot and the baselines: what evaluation, DAgger and analysis all fly
    "pilots": ({"tasks", "models", "expert", "sim.contract"}, {"lightning", "pytorch_lightning"}),
}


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


def stage_violations(stage: str) -> list[str]:
    allowed, forbidden_libs = RULES[stage]
    bad = []
    for path in sorted((SRC / stage).rglob("*.py")):
        for name in sorted(imports_of(path)):
            parts = name.split(".")
            if parts[0] in forbidden_libs:
                bad.append(f"{path.relative_to(SRC)} imports {name}")
            if parts[0] != "causalnav" or len(parts) < 2:
                continue
            target = parts[1]
            if target in SHARED or target == stage or target not in STAGES:
                continue
            rest = ".".join(parts[1:])
            if not any(rest == a or rest.startswith(a + ".") for a in allowed):
                # `from causalnav.tasks.protocol import Task` also names causalnav.tasks.protocol.Task
                if not any(".".join(parts[1:k]) in allowed for k in range(2, len(parts))):
                    bad.append(f"{path.relative_to(SRC)} imports {name}")
    return bad


@pytest.mark.parametrize("stage", sorted(RULES))
def test_stage_imports_only_what_it_may(stage: str) -> None:
    assert stage in STAGES
    assert stage_violations(stage) == []


def test_the_checker_sees_function_level_imports_and_importlib_strings(tmp_path: Path) -> None:
    probe = tmp_path / "probe.py"
    probe.write_text(
        "import importlib\n"
        "def f():\n"
        "    from causalnav.training import train\n"
        "    return importlib.import_module('causalnav.expert.tasks')\n"
    )
    assert {"causalnav.training", "causalnav.expert.tasks"} <= imports_of(probe)


def test_models_and_a_loaded_run_do_not_import_lightning() -> None:
    import subprocess
    import sys

    code = ("import sys, causalnav.models, causalnav.models.run; "
            "print(any(m.split('.')[0] in ('lightning', 'pytorch_lightning') for m in sys.modules))")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert done.stdout.strip() == "False"

