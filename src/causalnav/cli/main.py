"""The ``causalnav`` command. Each module in ``COMMAND_MODULES`` adds its own commands.

Commands are thin: they parse arguments and call one library function. Heavy imports (torch,
mujoco) happen inside the command functions so ``causalnav --help`` stays fast.
"""

from __future__ import annotations

import importlib

import typer

app = typer.Typer(
    name="causalnav",
    help="Causal navigation: simulate, collect expert data, train and compare models.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
)

#: Modules of ``causalnav.cli`` in pipeline order; each defines ``register(app: typer.Typer)``.
COMMAND_MODULES = ("sim", "collect", "data", "train", "table", "evaluate", "dagger", "analysis", "reproduce")

for _name in COMMAND_MODULES:
    importlib.import_module(f"causalnav.cli.{_name}").register(app)


@app.callback()
def _main() -> None:
    """Causal navigation by continuous-time neural networks."""


def run() -> None:
    """Console-script entry point: run the app; user errors print one red line and exit 2."""
    from causalnav.errors import CausalnavError

    try:
        app()
    except CausalnavError as err:
        typer.secho(f"error: {err}", fg=typer.colors.RED, err=True)
        raise SystemExit(2) from None


if __name__ == "__main__":
    run()
