"""The base of every typed configuration section (:mod:`bakgrasp.schema`).

A :class:`Section` is a frozen pydantic model that refuses unknown keys and holds no defaults: the values
come from ``conf/`` (through :func:`bakgrasp.config.settings`).  ``section.replace(key=value)`` is a
validated copy, for code and tests that vary one setting of a composed configuration.
"""

from __future__ import annotations

from typing import Any, TypeVar

from pydantic import BaseModel, ConfigDict

S = TypeVar("S", bound="Section")


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)

    def replace(self: S, **changes: Any) -> S:
        """A copy with ``changes`` applied, validated like the original."""
        return type(self).model_validate({**self.model_dump(), **changes})

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data (tuples as lists): what hashes, logs and model files store."""
        return self.model_dump(mode="json")
