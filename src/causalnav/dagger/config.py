"""What a DAgger run does: :class:`DaggerConfig`, the seeds of its flights, and its rule.

Rule (named ``beta-mixing``): in round ``k`` (1..K) the expert's command is executed in a share
``beta_k = beta * beta_decay ** (k - 1)`` of the control periods (``hold_s`` seconds each, drawn
per episode from a seeded stream), the learner's otherwise; the expert labels every step either
way (:class:`~causalnav.expert.shadow.ShadowedFlight`). Per-period rather than per-step mixing
lets the learner drift for a second before the expert pulls it back, which is what puts the
recovery states into the data.

Seeds: slot ``j`` of round ``k``, attempt ``a`` flies the episode seed ``SeedSequence([seed,
DAGGER_STREAM, k, j, a])`` -> uint32 (a new world and start, as collection's seeds give). The
evaluation's seeds lie above 2**32 (:mod:`causalnav.evaluation.config`), so no round is judged on
starts it trained on.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from causalnav.errors import ConfigError
from causalnav.parallel import check_workers

#: Sub-stream of the DAgger flight seeds.
DAGGER_STREAM = 0xDA66
#: The rule's name, stored with the run.
RULE = "beta-mixing"
#: The labels a round's flights can be retrained on.
DAGGER_LABELS = ("expert", "target", "avoid")


def dagger_seed(seed: int, round_: int, slot: int, attempt: int) -> int:
    """The episode seed (uint32) of attempt ``attempt`` of slot ``slot`` in round ``round_``."""
    return int(np.random.SeedSequence([int(seed), DAGGER_STREAM, int(round_), int(slot),
                                       int(attempt)]).generate_state(1)[0])


def _positive_int(name: str, value: object, flag: str) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value <= 0:
        raise ConfigError(f"{flag}={value!r}; give a positive integer")


@dataclass(frozen=True)
class DaggerConfig:
    """Settings of one DAgger run.

    Attributes:
        run: the learner to start from (a run folder of ``causalnav train``).
        rounds: rounds K; episodes: flights per round (in clear weather, as the expert data).
        protocol: ``free`` or ``paper`` (how the learner's direction is flown).
        out: the DAgger folder (``round-<k>/{data,runs,eval}``, ``baselines/``, the table).
        task, world, image_size: the flights' task, world and camera size; None: the run's.
            A run trained for another task or image size is refused (its frames or its
            scenario would not be the ones it learned).
        data: the expert dataset retrained on beside the rounds (validation and test stay on
            its held-out episodes); None: the run's own dataset.
        workers, ray_address: where the flights run (the records do not depend on it).
        seed: seeds the flights (see the module docstring).
        beta, beta_decay, hold_s: the rule (see the module docstring).
        epochs: training epochs per round, warm-started from the previous round's weights.
        label: what the rounds retrain on: ``"expert"`` (the shadow expert's command at each
            flown state) or ``"target"`` (the straight line to the target from each flown
            state, :func:`causalnav.data.labels.target_labels`) or ``"avoid"`` (the direction
            around what each flown state's frame shows, :mod:`causalnav.expert.avoid`: every
            round's flights are relabelled with :func:`causalnav.data.relabel.relabel`, with the
            settings the expert dataset was relabelled with, which it must have been); None: the
            run's own label when it is one of these, else ``"expert"``. The learner's own motion
            (``displacement``) is no label for its own states, so it is refused.
        time_limit_s: simulated seconds per flight.
        eval_trials, eval_seed, eval_cells: the evaluation of every round (and the baselines)
            through ``evaluate``; cells default to ``<task>-clear``.
        max_attempts: attempts per slot whose placement may fail.
        progress: show progress bars.
    """

    run: str
    rounds: int = 3
    episodes: int = 20
    protocol: str = "free"
    out: Path = Path("dagger")
    task: str | None = None
    world: str | None = None
    image_size: int | None = None
    data: str | None = None
    workers: int = 1
    ray_address: str | None = None
    seed: int = 0
    beta: float = 0.5
    beta_decay: float = 0.5
    hold_s: float = 1.0
    epochs: int = 5
    label: str | None = None
    time_limit_s: float = 30.0
    eval_trials: int = 20
    eval_seed: int = 777
    eval_cells: tuple[str, ...] = ()
    max_attempts: int = 20
    progress: bool = True

    def __post_init__(self) -> None:
        from causalnav.pilots import check_protocol

        object.__setattr__(self, "run", str(self.run))
        object.__setattr__(self, "out", Path(self.out))
        object.__setattr__(self, "eval_cells", tuple(self.eval_cells))
        _positive_int("rounds", self.rounds, "--rounds")
        _positive_int("episodes", self.episodes, "--episodes")
        _positive_int("epochs", self.epochs, "--epochs")
        _positive_int("eval_trials", self.eval_trials, "--eval-trials")
        _positive_int("max_attempts", self.max_attempts, "--max-attempts")
        check_protocol(self.protocol)
        if self.label is not None and self.label not in DAGGER_LABELS:
            raise ConfigError(f"--label {self.label!r}; DAgger relabels the learner's states with one of "
                              f"{', '.join(DAGGER_LABELS)} (its own motion is no label for them)")
        check_workers(self.workers)
        for name in ("seed", "eval_seed"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"--{name.replace('_', '-')}={value!r}; use a non-negative integer")
        for name in ("beta", "beta_decay"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and 0.0 <= value <= 1.0):
                raise ConfigError(f"--{name.replace('_', '-')}={value!r}; use a number in [0, 1]")
        for name in ("hold_s", "time_limit_s"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"--{name.replace('_', '-')}={value!r}; give a positive number of seconds")

    def beta_of(self, round_: int) -> float:
        """The expert's share of control in round ``round_`` (1-based)."""
        return float(self.beta * self.beta_decay ** (round_ - 1))

    def identity(self) -> dict[str, Any]:
        """What identifies the run's results (stored in ``dagger.json``; a resumed run must
        match): everything but the rounds (more may be added), workers, Ray and display."""
        d = asdict(self)
        for key in ("rounds", "workers", "ray_address", "progress", "out", "label"):
            d.pop(key)
        d["eval_cells"] = list(self.eval_cells)
        d["rule"] = RULE
        return d
