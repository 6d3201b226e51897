"""Rig descriptions: ``--rig``/``--ft`` strings and rig TOML files."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

__all__ = ["RigSpec", "parse_rig", "open_rig"]


@dataclass
class RigSpec:
    arm: str = "sim"
    arm_target: str = "sand"
    ft: str | None = None
    ft_target: str | None = None
    options: dict[str, Any] = field(default_factory=dict)


def parse_rig(rig: str | None = None, ft: str | None = None, config: Any = None) -> RigSpec:  # placeholder
    raise NotImplementedError


def open_rig(spec: RigSpec) -> Any:  # placeholder
    raise NotImplementedError
