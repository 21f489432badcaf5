"""The repository holds source, small fixtures and docs: no wheels, datasets, videos or
checkpoints. A tracked file over :data:`MAX_BYTES` fails here unless :data:`ALLOWED` names it
(with the reason it must live in git)."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAX_BYTES = 1_000_000
#: path (relative to the repository root) -> why a file this large belongs in the repository
ALLOWED: dict[str, str] = {}


def tracked_files() -> list[Path]:
    """Every file git tracks (``git ls-files``), as paths under :data:`ROOT`."""
    out = subprocess.run(["git", "ls-files", "-z"], cwd=ROOT, check=True, capture_output=True).stdout
    return [ROOT / name for name in out.decode().split("\0") if name]


def oversized(files: list[Path], limit: int = MAX_BYTES) -> list[str]:
    """``"<path>: <n> bytes"`` for each existing file over ``limit`` that :data:`ALLOWED` lacks."""
    found = []
    for path in files:
        rel = path.relative_to(ROOT).as_posix()
        if path.is_file() and path.stat().st_size > limit and rel not in ALLOWED:
            found.append(f"{rel}: {path.stat().st_size} bytes")
    return found


def test_no_tracked_file_is_over_1_mb_unless_allowed() -> None:
    files = tracked_files()
    assert any(p.name == "pyproject.toml" for p in files)  # git answered for this checkout
    assert oversized(files) == [], ("binaries do not belong in git: git rm them, or add them to "
                                    "ALLOWED in tests/test_repository.py with the reason")


def test_the_check_finds_a_large_tracked_file() -> None:
    big = ROOT / "pyproject.toml"  # a real tracked file, judged against a limit it exceeds
    assert oversized([big], limit=10) == [f"pyproject.toml: {big.stat().st_size} bytes"]
    assert oversized([big]) == []


def test_binaries_are_ignored_at_the_root() -> None:
    names = ["x.whl", "data.zarr", "flight.mp4", "docs/x.png"]
    out = subprocess.run(["git", "check-ignore", "--no-index", *names], cwd=ROOT,
                         capture_output=True, text=True).stdout.split()
    assert out == names
    kept = subprocess.run(["git", "check-ignore", "--no-index", "docs/assets/picture.png"], cwd=ROOT,
                          capture_output=True, text=True)
    assert kept.returncode == 1  # the docs' own pictures may be committed


def test_the_readme_is_a_front_door_and_its_results_come_from_a_generated_page() -> None:
    readme = (ROOT / "README.md").read_text()
    assert len(readme.splitlines()) <= 250  # the rest lives in docs/
    assert "bash scripts/setup.sh && causalnav reproduce --preset smoke --out results/" in readme
    assert "python -m pytest" in readme
    results = readme[readme.index("## Results"):readme.index("## Where to go next")]
    page = re.search(r"\(docs/(results/[\w-]+\.md)\)", results)
    assert page, "the README's results name the generated page they are copied from"
    generated = (ROOT / "docs" / page.group(1)).read_text()
    rows = [line for line in results.splitlines() if line.startswith("|")]
    assert rows and all(row in generated for row in rows), "copy the table from the page, not by hand"
