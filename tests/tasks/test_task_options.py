"""Task options: fields of a task's config set by name (collect --target-size, --start-yaw-offset)."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.errors import ConfigError
from causalnav.sim import make_env
from causalnav.tasks.protocol import make_task

ENV = "causalnav/Forest-v1"


def _target_pixels(task) -> int:
    env = make_env(ENV, task=task, image_size=128)
    try:
        env.reset(seed=3)
        u = env.unwrapped
        return int((u.render_frame(segmentation=True).seg == u.target_geom_id).sum())
    finally:
        env.close()


def test_a_larger_target_cube_covers_more_pixels_of_the_same_start():
    small = _target_pixels(make_task("static"))
    large = _target_pixels(make_task("static", {"target_size": 1.0}))
    assert small >= 1 and large >= 2.5 * small  # twice the side: about four times the area


def test_the_next_reset_restores_the_marker_size_of_a_task_without_the_option():
    env = make_env(ENV, task=make_task("static", {"target_size": 1.5}), image_size=32)
    try:
        env.reset(seed=0)
        u = env.unwrapped
        np.testing.assert_allclose(u.model.geom_size[u.target_geom_id], 0.75)
        u.task = make_task("hiking")
        env.reset(seed=0)
        np.testing.assert_allclose(u.model.geom_size[u.target_geom_id], 0.25)
    finally:
        env.close()


def test_unknown_or_out_of_range_options_are_refused():
    with pytest.raises(ConfigError, match=r"no option\(s\) \['colour'\]; its options: .*target_size"):
        make_task("static", {"colour": "blue"})
    with pytest.raises(ConfigError, match=r"target size 9.0 must be in \(0, 5\] m"):
        make_task("static", {"target_size": 9.0})
    with pytest.raises(ConfigError, match="no option"):
        make_task("chase", {"min_bearing_deg": 15.0})  # chase has no static target to offset
    with pytest.raises(ConfigError, match=r"target size 9.0 must be in \(0, 5\] m"):
        make_task("hiking", {"target_size": 9.0})


def test_chase_and_hiking_fly_the_cube_size_they_are_given():
    """The table4 recipe's 1 m cube on every task: chase's moving cube and hiking's blazes."""
    import mujoco

    for task, index in (("chase", 0), ("hiking", 1)):
        env = make_env(ENV, task=make_task(task, {"target_size": 1.0}), image_size=32)
        try:
            env.reset(seed=3)
            u = env.unwrapped
            name = "target" if index == 0 else f"blaze_{index}_geom"
            geom = mujoco.mj_name2id(u.model, mujoco.mjtObj.mjOBJ_GEOM, name)
            assert u.task.failure is None
            np.testing.assert_allclose(u.model.geom_size[geom], 0.5)
        finally:
            env.close()


def test_evaluation_flies_the_cube_size_it_is_given_on_the_static_target_tasks(tmp_path):
    from causalnav.evaluation import EvalConfig, evaluate, read_records
    from causalnav.evaluation.config import EvalConfig as Config

    assert Config(pilots=("forward",), target_size=1.0).task_options("static-detour") == {"target_size": 1.0}
    assert Config(pilots=("forward",), target_size=1.0).task_options("chase") == {"target_size": 1.0}
    assert Config(pilots=("forward",), target_size=1.0).task_options("hiking") == {"target_size": 1.0}
    assert Config(pilots=("forward",), target_size=0.5).task_options("static") == {}
    with pytest.raises(ConfigError, match="target size"):
        Config(pilots=("forward",), target_size=0.0)
    out = evaluate(EvalConfig(pilots=("straight",), trials=1, out=tmp_path, target_size=1.0, progress=False,
                              time_limit_s=3.0))
    settings = next(out.rglob("settings.json"))
    assert '"target_size": 1.0' in settings.read_text()
    assert len(read_records(settings.parent)) == 1
