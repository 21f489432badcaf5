"""``python -m causalnav.sim.airsim settings | standin``: the settings file's path, or the stand-in server."""

from __future__ import annotations

import argparse
import signal
import threading
from typing import Any


def main(argv: list[str] | None = None) -> None:
    """Print the shipped settings path, or serve the stand-in until interrupted."""
    parser = argparse.ArgumentParser(prog="python -m causalnav.sim.airsim")
    sub = parser.add_subparsers(dest="command", required=True)
    sub.add_parser("settings", help="print the path of causalnav's Cosys-AirSim settings file")
    serve = sub.add_parser("standin", help="serve the MuJoCo stand-in for Cosys-AirSim (no Unreal needed)")
    serve.add_argument("--world", default="forest", help="MuJoCo world kind (forest, neighborhood)")
    serve.add_argument("--world-seed", type=int, default=0, help="world seed")
    serve.add_argument("--port", type=int, default=41451, help="port on 127.0.0.1")
    serve.add_argument("--settings", default=None, help="settings JSON file to serve (default: the shipped one)")
    serve.add_argument("--capture-size", type=int, default=None,
                       help="serve the shipped settings with this camera capture size, px (faster when small)")
    args = parser.parse_args(argv)
    if args.command == "settings":
        from causalnav.sim.airsim.settings import settings_path

        print(settings_path())
        return
    import causalnav  # noqa: F401  (headless rendering)
    from causalnav.sim.airsim.standin import StandIn, StandInConfig, standin_settings

    text = None if args.settings is None else open(args.settings, encoding="utf-8").read()
    if args.capture_size is not None:
        text = standin_settings(args.capture_size)
    server = StandIn(StandInConfig(world=args.world, world_seed=args.world_seed, settings=text), port=args.port)
    print(f"stand-in for Cosys-AirSim on {server.start()} ({args.world} world {args.world_seed}); Ctrl-C stops it",
          flush=True)

    def interrupt(*_: Any) -> None:
        raise KeyboardInterrupt

    signal.signal(signal.SIGTERM, interrupt)  # `kill` stops it as cleanly as Ctrl-C
    try:
        threading.Event().wait()
    except KeyboardInterrupt:
        pass
    finally:
        server.stop()


if __name__ == "__main__":
    main()
