"""The expert as a labeller beside any pilot (ShadowedFlight), and noise injection (DART)."""

from __future__ import annotations

import numpy as np
import pytest

from causalnav.data.record import record_expert_flight, record_flight
from causalnav.data.schema import FLOWN_BY_LEARNER, FLOWN_BY_NOISE
from causalnav.errors import ConfigError
from causalnav.expert import ExpertConfig, NoiseConfig, ShadowedFlight, expert_label
from causalnav.sim import make_env

ENV = "causalnav/Forest-v1"
EXPERT = ExpertConfig(yaw="velocity")


class Replay:
    """Flies recorded commands, one per step (a learner whose flight is known in advance)."""

    name = "replay"

    def __init__(self, commands: np.ndarray) -> None:
        self.commands = commands

    def reset(self, env, obs, info) -> None:
        self.i = 0

    def act(self, obs, info) -> np.ndarray:
        self.i += 1
        return np.asarray(self.commands[min(self.i - 1, len(self.commands) - 1)], dtype=np.float64)


class Dive:
    """Flies straight into the ground."""

    name = "dive"

    def reset(self, env, obs, info) -> None:
        pass

    def act(self, obs, info) -> np.ndarray:
        return np.array([0.0, 0.0, -3.0, float(info["yaw"])])


@pytest.fixture(scope="module")
def env():
    env = make_env(ENV, task="static", image_size=32, max_steps=1200)
    yield env
    env.close()


def _successful(env, noise=None, start=0):
    for seed in range(start, start + 10):
        result = record_expert_flight(env, ENV, seed, expert=EXPERT, image_size=32, noise=noise)
        if result.episode is not None:
            return seed, result.episode
    raise AssertionError("no successful expert flight in 10 seeds")


def test_expert_label_is_the_unit_heading_frame_direction():
    label = expert_label(np.array([0.0, 2.0, 0.0]), yaw=np.pi / 2)
    np.testing.assert_allclose(label, [1.0, 0.0, 0.0], atol=1e-6)
    assert np.isnan(expert_label(None, 0.0)).all()
    assert np.isnan(expert_label(np.zeros(3), 0.0)).all()


def test_the_expert_alone_labels_every_state_it_flies(env):
    _, episode = _successful(env)
    assert episode.has_expert_labels
    assert (episode["flown_by"] == 0).all() and episode["labelled"].all()
    norms = np.linalg.norm(episode["label"], axis=1)
    np.testing.assert_allclose(norms, 1.0, atol=1e-5)


@pytest.mark.slow
def test_the_shadow_label_at_a_state_equals_the_experts_when_it_flies_that_state_itself(env):
    seed, flown = _successful(env)
    # the learner replays the expert's own commands: the same states, flown by someone else
    shadow = ShadowedFlight(EXPERT, Replay(flown["command"]), beta=0.0, seed=seed)
    result = record_flight(env, ENV, seed, shadow, image_size=32, keep="any")
    shadowed = result.episode
    assert shadowed is not None and shadowed.length == flown.length
    assert (shadowed["flown_by"] == FLOWN_BY_LEARNER).all()
    np.testing.assert_array_equal(shadowed["position"], flown["position"])
    np.testing.assert_array_equal(shadowed["label"], flown["label"])
    np.testing.assert_array_equal(shadowed["labelled"], flown["labelled"])


@pytest.mark.slow
def test_a_noisy_collections_labels_are_the_clean_expert_commands(env):
    noise = NoiseConfig(sigma=0.6, hold_s=0.5)
    seed, noisy = _successful(env, noise=noise)
    assert (noisy["flown_by"] == FLOWN_BY_NOISE).all()
    # the executed command carries the noise: its direction is not the label
    from causalnav.geometry import quaternion_yaw, world_to_heading

    executed = world_to_heading(noisy["command"][:, :3].astype(np.float64), quaternion_yaw(noisy["quaternion"]))
    executed /= np.linalg.norm(executed, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((executed * noisy["label"]).sum(axis=1), -1, 1)))
    assert np.median(angle) > 3.0
    # the label is what the expert wants at each of those states: a shadow expert beside a
    # learner that replays the noisy commands labels them the same
    shadow = ShadowedFlight(EXPERT, Replay(noisy["command"]), beta=0.0, seed=seed)
    replayed = record_flight(env, ENV, seed, shadow, image_size=32, keep="any").episode
    assert replayed is not None
    np.testing.assert_array_equal(replayed["position"], noisy["position"])
    np.testing.assert_array_equal(replayed["label"], noisy["label"])


def test_noise_is_seeded_and_time_correlated(env):
    a = ShadowedFlight(EXPERT, noise=NoiseConfig(sigma=1.0, hold_s=0.5), seed=3)
    b = ShadowedFlight(EXPERT, noise=NoiseConfig(sigma=1.0, hold_s=0.5), seed=3)
    obs, info = env.reset(seed=0)
    for pilot in (a, b):
        pilot.reset(env.unwrapped, obs, info)
    draws = np.array([a.noise_at(k) for k in range(40)])
    np.testing.assert_array_equal(draws, [b.noise_at(k) for k in range(40)])
    assert (draws[:, 2] == 0).all()  # vertical motion stays clean
    assert len({tuple(d) for d in draws}) == 4  # a new draw every 10 steps (0.5 s at 20 Hz)


def test_a_learner_that_crashes_still_yields_its_labelled_records_up_to_the_crash(env):
    shadow = ShadowedFlight(EXPERT, Dive(), beta=0.0, seed=0)
    result = record_flight(env, ENV, 0, shadow, image_size=32, keep="any")
    assert result.reason == "collision"
    assert result.episode is not None and result.episode.length == result.steps
    assert result.episode["labelled"].any()
    # the expert would climb back: its labels point up while the learner dives
    labels = result.episode["label"][result.episode["labelled"]]
    assert (labels[-3:, 2] > 0).all()


def test_bad_noise_and_mixing_settings_are_refused():
    with pytest.raises(ConfigError, match="noise level >= 0"):
        NoiseConfig(sigma=-0.1)
    with pytest.raises(ConfigError, match="positive number of seconds"):
        NoiseConfig(sigma=0.1, hold_s=0)
    with pytest.raises(ConfigError, match="beta"):
        ShadowedFlight(EXPERT, Dive(), beta=1.5)
