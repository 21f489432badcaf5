"""The package imports, says its version, and the CLI lists its commands."""

from __future__ import annotations

import subprocess
import sys

import causalnav


def test_code_version_names_the_package_version() -> None:
    assert causalnav.code_version().startswith(causalnav.__version__)


def test_cli_help_runs_and_exits_zero() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "causalnav.cli.main", "--help"], capture_output=True, text=True, check=False
    )
    assert out.returncode == 0, out.stderr
    assert "causalnav" in out.stdout.lower() or "Usage" in out.stdout
