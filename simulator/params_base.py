"""The shared pieces of the parameter models (simulator.params): the field helper ``_q`` (a
default, its unit and its meaning), the frozen, strict base model ``_Model`` and standard gravity.
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field

GRAVITY = 9.81
"""Standard gravity used for the static wheel load [m/s²]."""


def _q(default: Any, unit: str, description: str, **kwargs: Any) -> Any:
    """A parameter field: its default, its unit and what it is."""
    return Field(default, description=description, json_schema_extra={"unit": unit}, **kwargs)


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)
