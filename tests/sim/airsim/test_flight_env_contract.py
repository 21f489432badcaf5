"""The env contract in code: both backends, ``CausalNavEnv`` (MuJoCo) and AirSim-v0 (here on the
stand-in, ``conftest.aligned``), satisfy :class:`causalnav.sim.contract.FlightEnv`.

Every member the Protocol names exists on the unwrapped env with the right kind after a reset:
methods are callable and answer with the documented shapes, properties are readable values of
the documented type, and ``info`` holds every entry of ``INFO_KEYS``.
"""

from __future__ import annotations

import inspect
from typing import Any

import numpy as np

import causalnav
from causalnav.sim import make_env
from causalnav.sim.contract import INFO_KEYS, Camera, FlightEnv, Frame

SIZE = 32
#: Protocol members that are methods (called below) and those that are data or properties.
METHODS = {name for name, value in vars(FlightEnv).items()
           if inspect.isfunction(value) and not name.startswith("_")}
PROPERTIES = {name for name, value in vars(FlightEnv).items() if isinstance(value, property)}
ATTRIBUTES = set(FlightEnv.__annotations__)


def check_flight_env(env: Any) -> None:
    """Assert the gymnasium env ``env`` (made with a task) keeps the :class:`FlightEnv` contract."""
    obs, info = env.reset(seed=5)
    u = env.unwrapped
    assert isinstance(u, FlightEnv)
    assert METHODS >= {"lidar_scan", "sim_state", "set_marker", "render_frame"}  # the check sees them
    for name in METHODS:
        assert callable(getattr(u, name)), name
    for name in PROPERTIES | ATTRIBUTES:
        assert hasattr(u, name), name
    assert set(INFO_KEYS) <= set(info), set(INFO_KEYS) - set(info)
    _, _, _, _, info = env.step(np.zeros(4, dtype=np.float32))
    assert set(INFO_KEYS) <= set(info), set(INFO_KEYS) - set(info)
    assert np.asarray(u.position).shape == (3,) and np.allclose(u.position, info["position"])
    assert isinstance(u.yaw, float) and isinstance(u.time, float) and u.time > 0
    assert len(u.bounds) == 4 and isinstance(u.max_obstacle_height, float)
    assert u.control_rate_hz == causalnav.sim.CONTROL_RATE_HZ
    assert isinstance(u.camera, Camera) and u.camera.size == obs["image"].shape[0]
    assert u.camera.intrinsics().shape == (3, 3)
    assert isinstance(u.n_markers, int) and u.n_markers >= 1 and isinstance(u.target_geom_id, int)
    assert u.marker_positions().shape == (u.n_markers, 3)
    spot = u.position + np.array([3.0, 0.0, 0.0])
    u.set_marker(0, spot)
    np.testing.assert_allclose(u.marker_positions()[0], spot, atol=1e-6)
    u.hide_marker(0)
    assert np.isnan(u.marker_positions()[0]).all()
    scan = u.lidar_scan()
    assert scan.ndim == 2 and scan.shape[1] == 3 and u.lidar_origin().shape == (3,)
    pos, rot = u.camera_pose()
    assert pos.shape == (3,) and rot.shape == (3, 3)
    frame = u.render_frame()
    assert isinstance(frame, Frame) and frame.rgb.shape == obs["image"].shape and frame.rgb.dtype == np.uint8
    state = u.sim_state()
    assert {"qpos", "qvel", "mocap_pos"} <= set(state) and state["mocap_pos"].shape == (u.n_markers, 3)
    assert {"fovy_deg", "pos", "quat"} <= set(u.camera_settings())
    assert isinstance(u.world_info(), dict)
    assert u.episode_seed == 5 and isinstance(u.procedural_world, bool)
    assert u.task is not None and u.task.name == "static"
    assert (u.world is not None) == u.procedural_world and (u.world_seed is not None) == u.procedural_world


def test_the_mujoco_env_keeps_the_flight_env_contract() -> None:
    env = make_env("forest", task="static", image_size=SIZE, max_steps=50)
    try:
        check_flight_env(env)
    finally:
        env.close()


def test_airsim_keeps_the_flight_env_contract(aligned: Any) -> None:
    env = make_env("airsim", task="static", image_size=SIZE, max_steps=50, **aligned.kwargs)
    try:
        check_flight_env(env)
    finally:
        env.close()
