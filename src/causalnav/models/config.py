"""``ModelConfig``: everything needed to rebuild a policy (name, image size, head settings)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from causalnav.errors import ConfigError, check_fields
from causalnav.models.conv_head import conv_output_shape
from causalnav.models.registry import get_head

__all__ = ["ModelConfig"]


@dataclass(frozen=True)
class ModelConfig:
    """Frozen description of a policy, JSON-able through :meth:`to_dict` / :meth:`from_dict`.

    Attributes:
        name: registered model name (see ``causalnav.models.MODEL_NAMES``).
        image_size: square input images, pixels (64, 128, 256, ... anything >= 32).
        feature_dim: width of the linear projection after the conv head (paper's code: 64).
        feature_dropout: dropout before that projection (paper's code: 0.5).
        head: the head's own frozen config (for example ``LSTMConfig(units=32)``); ``None``
            means the head's defaults.
    """

    name: str
    image_size: int = 128
    feature_dim: int = 64
    feature_dropout: float = 0.5
    head: Any = field(default=None)

    def __post_init__(self) -> None:
        spec = get_head(self.name)
        if self.head is None:
            object.__setattr__(self, "head", spec.config_cls())
        if not isinstance(self.head, spec.config_cls):
            raise ConfigError(
                f"model {self.name!r} needs head settings of type {spec.config_cls.__name__}, "
                f"got {type(self.head).__name__}"
            )
        if isinstance(self.image_size, bool) or not isinstance(self.image_size, int):
            raise ConfigError(f"image_size must be an int number of pixels, got {self.image_size!r}")
        conv_output_shape(self.image_size)  # raises ConfigError when too small
        if not isinstance(self.feature_dim, int) or self.feature_dim < 1:
            raise ConfigError(f"feature_dim must be a positive int, got {self.feature_dim!r}")
        if not 0.0 <= float(self.feature_dropout) < 1.0:
            raise ConfigError(f"feature_dropout must be in [0, 1), got {self.feature_dropout!r}")

    def to_dict(self) -> dict[str, Any]:
        """JSON-able dict; ``ModelConfig.from_dict(c.to_dict()) == c``."""
        return {
            "name": self.name,
            "image_size": self.image_size,
            "feature_dim": self.feature_dim,
            "feature_dropout": self.feature_dropout,
            "head": dataclasses.asdict(self.head),
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> ModelConfig:
        """Inverse of :meth:`to_dict`; unknown keys raise ConfigError."""
        data = dict(data)
        if "name" not in data:
            raise ConfigError("model config needs a 'name' (one of the registered models)")
        spec = get_head(data["name"])
        head = data.pop("head", None) or {}
        check_fields(cls, data)
        return cls(**data, head=make_head_config(spec.config_cls, head, data["name"]))

    @classmethod
    def create(cls, name: str, image_size: int = 128, **overrides: Any) -> ModelConfig:
        """Build from a name and flat overrides: top-level fields or the head's fields."""
        spec = get_head(name)
        top = {f.name for f in dataclasses.fields(cls)} - {"name", "image_size", "head"}
        top_kw = {k: v for k, v in overrides.items() if k in top}
        head_kw = {k: v for k, v in overrides.items() if k not in top}
        head = make_head_config(spec.config_cls, head_kw, name, extra_allowed=top)
        return cls(name=name, image_size=image_size, head=head, **top_kw)


def make_head_config(
    config_cls: type, values: dict[str, Any], name: str, extra_allowed: set[str] | None = None
) -> Any:
    """Instantiate a head config, turning lists into tuples and unknown keys into ConfigError."""
    fields = {f.name for f in dataclasses.fields(config_cls)}
    unknown = set(values) - fields
    if unknown:
        allowed = sorted(fields | (extra_allowed or set()))
        raise ConfigError(f"unknown setting(s) {sorted(unknown)} for model {name!r}; allowed: {allowed}")
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in values.items()}
    return config_cls(**values)
