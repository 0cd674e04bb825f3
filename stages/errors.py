"""The one exception type users see: the CLI prints its message as one line and exits 2."""

from __future__ import annotations


class MtrackError(Exception):
    """A user-facing error: bad input, a missing file, a mismatched artifact.

    The message must name the file and, where there is one, the field at fault.
    """


class ArtifactError(MtrackError):
    """An artifact on disk does not match the schema the reader expects."""


class ParamsError(MtrackError):
    """params.yaml or a CLI override does not fit the stage's typed parameters."""
