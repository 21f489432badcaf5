"""The worker side of an evaluation: one trial, flown through the episode engine.

A trial is the first of its attempts whose task could be placed (:func:`fly_attempts` with
:func:`~causalnav.tasks.engine.placed`): an attempt with no valid scenario in its world and start
does not count, and the next one flies instead, for every pilot alike. Each worker process keeps
its envs (:func:`causalnav.sim.registry.cached_env`) and one pilot per spec, reused across trials;
the pilots that never read the image (:data:`~causalnav.pilots.WEATHER_BLIND`) fly an env that
renders no frames, except in the flights recorded as videos.
Records do not depend on the number of workers or on Ray: every trial is flown alone, with one
torch thread.
"""

from __future__ import annotations

import warnings
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING, Any

from causalnav.evaluation.config import TrialJob, trial_seeds
from causalnav.evaluation.interventions import make_intervention

if TYPE_CHECKING:
    from causalnav.data.record import EpisodeRecorder
    from causalnav.sim.contract import FlightEnv
    from causalnav.tasks import Outcome, Pilot
    from causalnav.tasks.engine import Flight


#: The task's own measures copied from its last ``info`` into a trial's record, where the task
#: has them (hiking: blazes reached of ``n_blazes``; chase: the share of the path followed;
#: occlusion: its kind and whether the target was hidden in flight). Records written before
#: they existed simply lack them.
TASK_MEASURES = ("markers_reached", "n_blazes", "path_fraction", "occlusion", "target_hidden")


@lru_cache(maxsize=16)
def _pilot(spec: str, protocol: str) -> Pilot:
    from causalnav.pilots import make_pilot

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # shown once in the main process by resolve_pilot
        return make_pilot(spec, protocol)


def fly_trial(job: TrialJob) -> dict[str, Any]:
    """Fly one trial (its attempts until one is placed); return its record (and its flight's
    files written under the cell folder when ``job.video``)."""
    import torch

    from causalnav.data.record import EpisodeRecorder
    from causalnav.pilots import WEATHER_BLIND
    from causalnav.sim.contract import CONTROL_RATE_HZ
    from causalnav.sim.registry import cached_env, renders_on_demand
    from causalnav.tasks.engine import fly_attempts, fly_episode, placed

    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # the same numbers whatever the number of workers
    try:
        env = cached_env(job.env_id, task=job.task, weather=job.weather, image_size=job.image_size,
                         max_steps=round(job.time_limit_s * CONTROL_RATE_HZ), task_options=job.task_options)
        if renders_on_demand(job.env_id):  # set for every trial: the env serves several pilots
            # a pilot that never reads the image flies without frames, unless its flight is recorded
            env.unwrapped.camera_on = job.video or job.pilot not in WEATHER_BLIND
        pilot = _pilot(job.pilot, job.protocol)
        # a backend without procedural worlds (AirSim) has one map: the seed places the start
        procedural = bool(env.unwrapped.procedural_world)

        def attempt(j: int) -> Flight[Any]:
            episode_seed, world_seed = trial_seeds(job.seed, job.trial, j)
            change = (make_intervention(job.intervention, episode_seed, at_s=job.intervention_s)
                      if job.intervention else None)
            recorder = EpisodeRecorder() if job.video else None
            return fly_episode(env, pilot, episode_seed,
                               options={"world_seed": world_seed} if procedural else None,
                               observers=[o for o in (change, recorder) if o is not None])

        flown = fly_attempts(attempt, keep=placed, max_attempts=job.max_attempts)
        if flown.kept is None or flown.attempt is None:
            return {"folder": job.folder, "trial": job.trial, "attempts": job.max_attempts, "episode_seed": None,
                    "world_seed": None, "success": False, "reason": "no-placement", "steps": 0,
                    "sim_time": 0.0, "path_length": 0.0, "min_clearance": None, "final_distance": None}
        flight, outcome = flown.kept, flown.kept.outcome
        observers = list(flight.observers)
        change = observers.pop(0) if job.intervention else None
        recorder = observers.pop(0) if job.video else None
        record: dict[str, Any] = {
            "folder": job.folder, "trial": job.trial, "attempts": flown.attempt + 1,
            "episode_seed": flight.seed,
            "world_seed": flight.options["world_seed"] if flight.options else None,
            "success": outcome.success, "reason": outcome.reason, "steps": outcome.steps,
            "sim_time": outcome.sim_time, "path_length": outcome.path_length,
            "min_clearance": outcome.min_clearance, "final_distance": outcome.final_distance}
        record.update({k: outcome.task[k] for k in TASK_MEASURES if k in outcome.task})
        if change is not None:
            record.update(change.summary())
        if recorder is not None and outcome.steps > 0:
            record["flight"] = _save_flight(job, env.unwrapped, recorder, outcome, flight.seed)
        return record
    finally:
        torch.set_num_threads(threads)


def _save_flight(job: TrialJob, env: FlightEnv, recorder: EpisodeRecorder, outcome: Outcome,
                 seed: int) -> dict[str, Any]:
    """Write the flight as an annotated video and as an episode group of ``flights/``."""
    from causalnav.data.export import render_frames, write_video
    from causalnav.data.record import episode_attrs
    from causalnav.data.schema import Episode
    from causalnav.data.store import write_episode_group

    folder = Path(job.folder)
    arrays = recorder.arrays()
    attrs = episode_attrs(env, job.env_id, weather=job.weather, weather_intensity=1.0, seed=seed,
                          image_size=job.image_size, pilot_config={"pilot": job.pilot,
                                                                    "protocol": job.protocol},
                          reason=outcome.reason, stats=dict(outcome.stats, steps=outcome.steps))
    episode = Episode(arrays, attrs).validate()
    frames = render_frames(arrays, attrs["camera"], 0, 40, True, float(attrs["control_rate_hz"]))
    video = write_video(frames, folder / "videos" / f"trial{job.trial:03d}.mp4", float(attrs["control_rate_hz"]))
    entry = write_episode_group(folder / "flights", job.trial, episode, seed=seed, attempt=0,
                                split="train")
    return {"video": str(video.relative_to(folder)), "entry": entry.to_dict(),
            "image_size": list(episode.image_size)}
