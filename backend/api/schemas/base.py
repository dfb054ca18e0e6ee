"""What every schema shares: the request base (unknown fields and non-finite numbers refused),
the error message, the largest id."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

MAX_ID = 2**62


class _In(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class Message(BaseModel):
    detail: str = Field(description="What went wrong, in words")
