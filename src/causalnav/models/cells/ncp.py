"""``ncp`` and ``wired-cfc`` cells: neurons on the paper's Neural Circuit Policy wiring."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from ncps.torch import WiredCfCCell
from ncps.wirings import NCP

from causalnav.errors import ConfigError
from causalnav.models.cells.ltc import BACKENDS, LTCCell
from causalnav.models.registry import register_model
from causalnav.models.runner import Cell

__all__ = ["NCPConfig", "NCPWiringConfig", "WiredCfCConfig", "WiredCfCMotorCell", "make_wiring"]


@dataclass(frozen=True)
class NCPWiringConfig:
    """The paper's NCP wiring (ncps defaults), shared by the ``ncp`` and ``wired-cfc`` cells.

    ``inter_neurons`` 12, ``command_neurons`` 32, ``motor_neurons`` 3 (= outputs),
    ``sensory_fanout`` 4, ``inter_fanout`` 4, ``recurrent_command_synapses`` 4, ``motor_fanin``
    6, ``wiring_seed`` 22222.
    """

    inter_neurons: int = 12
    command_neurons: int = 32
    motor_neurons: int = 3
    sensory_fanout: int = 4
    inter_fanout: int = 4
    recurrent_command_synapses: int = 4
    motor_fanin: int = 6
    wiring_seed: int = 22222

    def __post_init__(self) -> None:
        for key in ("inter_neurons", "command_neurons", "motor_neurons"):
            if getattr(self, key) < 1:
                raise ConfigError(f"ncp {key} must be >= 1, got {getattr(self, key)}")
        if self.sensory_fanout > self.inter_neurons or self.sensory_fanout < 1:
            raise ConfigError(
                f"sensory_fanout must be in 1..inter_neurons={self.inter_neurons}, got {self.sensory_fanout}"
            )
        if self.inter_fanout > self.command_neurons or self.inter_fanout < 1:
            raise ConfigError(
                f"inter_fanout must be in 1..command_neurons={self.command_neurons}, got {self.inter_fanout}"
            )
        if self.motor_fanin > self.command_neurons or self.motor_fanin < 1:
            raise ConfigError(
                f"motor_fanin must be in 1..command_neurons={self.command_neurons}, got {self.motor_fanin}"
            )
        if self.recurrent_command_synapses < 0:
            raise ConfigError(
                f"recurrent_command_synapses must be >= 0, got {self.recurrent_command_synapses}"
            )


@dataclass(frozen=True)
class NCPConfig(NCPWiringConfig):
    """The NCP wiring (:class:`NCPWiringConfig`) and the LTC solver settings.

    Solver: ``ode_unfolds`` 6 semi-implicit steps per control step, ``epsilon`` 1e-8, softplus
    constraints (``implicit_param_constraints``), ``backend`` of the fused recurrence (``auto``:
    the C++ kernel when it builds, else PyTorch ops).
    """

    ode_unfolds: int = 6
    epsilon: float = 1e-8
    implicit_param_constraints: bool = True
    backend: str = "auto"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.ode_unfolds < 1:
            raise ConfigError(f"ncp ode_unfolds must be >= 1, got {self.ode_unfolds}")
        if self.backend not in BACKENDS:
            raise ConfigError(f"ncp backend must be one of {BACKENDS}, got {self.backend!r}")


@dataclass(frozen=True)
class WiredCfCConfig(NCPWiringConfig):
    """CfC neurons (ncps ``WiredCfCCell``) on the same NCP wiring; ``mode`` of the CfC."""

    mode: str = "default"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.mode not in ("default", "pure", "no_gate"):
            raise ConfigError(f"wired-cfc mode must be default, pure or no_gate, got {self.mode!r}")


def make_wiring(config: NCPWiringConfig) -> NCP:
    """A fresh (unbuilt) ``ncps.wirings.NCP`` for these settings."""
    return NCP(
        inter_neurons=config.inter_neurons,
        command_neurons=config.command_neurons,
        motor_neurons=config.motor_neurons,
        sensory_fanout=config.sensory_fanout,
        inter_fanout=config.inter_fanout,
        recurrent_command_synapses=config.recurrent_command_synapses,
        motor_fanin=config.motor_fanin,
        seed=config.wiring_seed,
    )


@register_model("ncp", config=NCPConfig, description="NCP: LTC neurons on the 12/32/3 NCP wiring")
def build_ncp(config: NCPConfig, in_features: int) -> Cell:
    return LTCCell(
        make_wiring(config),
        in_features,
        ode_unfolds=config.ode_unfolds,
        epsilon=config.epsilon,
        implicit_param_constraints=config.implicit_param_constraints,
        backend=config.backend,
    )


class WiredCfCMotorCell(Cell):
    """ncps' ``WiredCfCCell``: state ``(B, N)``, output the motor layer ``(B, motor)``.

    ``dt`` (control steps) is the CfC's elapsed time.
    """

    def __init__(self, config: WiredCfCConfig, in_features: int) -> None:
        super().__init__()
        self.cfc = WiredCfCCell(in_features, make_wiring(config), mode=config.mode)
        self.input_size = in_features
        self.state_size = self.cfc.state_size
        self.output_size = self.cfc.output_size

    def forward(
        self, x: torch.Tensor, h: torch.Tensor, dt: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        """``x (B, F), h (B, N), dt (B,)`` -> ``(y (B, motor), h' (B, N))``."""
        return self.cfc(x, h, dt.unsqueeze(-1))


@register_model(
    "wired-cfc", config=WiredCfCConfig, description="CfC neurons on the NCP wiring (beyond the paper)"
)
def build_wired_cfc(config: WiredCfCConfig, in_features: int) -> Cell:
    return WiredCfCMotorCell(config, in_features)
