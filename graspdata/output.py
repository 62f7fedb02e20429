"""What every command writing a unified file shares: the early check that the output can be written, and the
report of what was written (converters, expand and merge use both)."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from graspdata.errors import GraspDataError


@dataclass
class Report:
    """Counts of a finished conversion (or expansion)."""

    path: Path
    samples: int = 0
    skipped: int = 0
    grasps: int = 0
    warnings: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)

    def summary(self, shown: int = 5) -> str:
        """One line of counts, then the first `shown` warnings (all of them are in /log)."""
        lines = [
            f"wrote {self.path}: {self.samples} samples, {self.grasps} grasps, "
            f"{self.skipped} samples skipped, {len(self.warnings)} warnings"
        ]
        lines += [f"  warning: {w}" for w in self.warnings[:shown]]
        if len(self.warnings) > shown:
            lines.append(f"  ... {len(self.warnings) - shown} more in /log (graspdata info)")
        return "\n".join(lines)


def check_writable(out: Path) -> None:
    """Fail early (exit 2) when the output cannot be created."""
    if out.is_dir():
        raise GraspDataError("output is a directory", out)
    parent = out.parent if str(out.parent) else Path(".")
    try:
        parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise GraspDataError(f"cannot create output folder ({exc.strerror})", parent) from None
    if not os.access(parent, os.W_OK):
        raise GraspDataError("output folder is not writable", parent)
