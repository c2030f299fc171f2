"""User-facing errors: each carries a one-line message that ``plan.py`` prints as ``error: <message>``.

Anything a user can get wrong (the image, the points, the checkpoints, the config) raises a subclass
of :class:`AngionavError`; programming errors stay ordinary exceptions with tracebacks.
The planners' own ``PlanningError`` lives in ``angionav.planning``; entry points catch both.
"""

from __future__ import annotations


class AngionavError(Exception):
    """Base class: ``str(err)`` is a single line meant for the user (newlines are folded)."""

    def __init__(self, message: str) -> None:
        super().__init__(" ".join(str(message).split()))

    @property
    def message(self) -> str:
        """The one-line message."""
        return str(self)


class InputImageError(AngionavError):
    """The image (or mask) file is missing, empty, truncated, not an image, or of the wrong shape."""


class RunError(AngionavError):
    """A run (training run folder, checkpoint or shipped model folder) is missing, corrupt, of the wrong kind,
    holds non-finite or pickled non-weight data, or does not fit its config (raised by ``angionav.runs``)."""


class NoVesselsError(AngionavError):
    """Segmentation found no vessel (or nothing a graph can be built from)."""


class PointError(AngionavError):
    """A source or target point lies outside the image or too far from any vessel."""


class DisconnectedError(AngionavError):
    """Source and target lie on vessel components that no route joins."""


class ConfigError(AngionavError):
    """A config key does not exist or has an unusable value."""


def one_line(exc: BaseException) -> str:
    """The first non-empty line of ``str(exc)``, prefixed by the class name when the text is empty.

    Used to turn library exceptions (PIL, pydicom, torch, omegaconf) into one-line messages.
    """
    for line in str(exc).splitlines():
        if line.strip():
            return line.strip()
    return type(exc).__name__
