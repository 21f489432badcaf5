"""``python -m causalnav``: the same command line as ``causalnav``."""

from causalnav.cli.main import run

run()
