"""A network asked for with arguments that do not go together: one line for the user, a ValueError in Python."""

from __future__ import annotations

from graspdata.errors import GraspDataError


class ModelConfigError(GraspDataError, ValueError):
    """Bad builder arguments (an unknown backbone, random weights frozen, anchors for the wrong levels...)."""
