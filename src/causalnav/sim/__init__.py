"""causalnav.sim: the quadrotor, its sensors, the Gymnasium env and the one way to build it.

``make_env(world, task=..., weather=..., intensity=..., image_size=..., max_steps=...)`` builds
an env (see :mod:`causalnav.sim.registry`); :class:`~causalnav.sim.contract.FlightEnv` is the
interface tasks and pilots rely on, and ``CONTROL_RATE_HZ`` the control rate.
"""

from causalnav.sim.contract import CONTROL_RATE_HZ, FlightEnv
from causalnav.sim.registry import ENV_IDS, ENV_WORLDS, cached_env, env_id_for, make_env

__all__ = ["CONTROL_RATE_HZ", "ENV_IDS", "ENV_WORLDS", "FlightEnv", "cached_env", "env_id_for", "make_env"]
