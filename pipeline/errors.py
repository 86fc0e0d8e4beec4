"""Project exception hierarchy.

Every failure the user can cause (bad config, missing or corrupt input, unwritable output) is a
:class:`UserError`; the CLI turns it into a one-line message on stderr and exit code 2. Anything
else is an internal failure (exit code 1).
"""

from __future__ import annotations


class PipelineError(Exception):
    """Base class of every error raised on purpose by this project."""


class UserError(PipelineError):
    """A problem with the user's input; reported in one line, exit code 2."""


class ConfigError(UserError):
    """A configuration file or override is malformed (unknown key, wrong type, out of range)."""


class InputError(UserError):
    """An input file or directory is missing, corrupt or inconsistent."""


class OutputError(UserError):
    """An output location cannot be written."""


class PolicyError(InputError):
    """A controller policy file is missing or incompatible."""
