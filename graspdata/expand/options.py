"""Options of `graspdata expand` (its command-line flags)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any


@dataclass
class ExpandOptions:
    """What to expand and how; None means the scheme's default."""

    scheme: str
    step: float | None = None
    center_crop: int | None = None
    size: tuple[int, int] | None = None
    crop_size: int = 112
    crop_margin: float = 1.0
    positive_only: bool = False
    lazy: bool = False
    quality_mode: str | None = None
    compression: str = "auto"
    limit: int | None = None
    progress: bool = True

    def parameters(self) -> dict[str, Any]:
        """The options that shape the output (recorded in the file's `expansion` attribute)."""
        skip = {"compression", "progress"}
        return {k: (list(v) if isinstance(v, tuple) else v) for k, v in asdict(self).items() if k not in skip}
