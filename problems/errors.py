"""Exceptions shared by the whole project.

``ConfigError`` marks a mistake in what the user asked for (an unknown name, a value
out of range): command-line front ends print its message on one line, without a
traceback. ``SingularStepError`` marks a posed QP whose KKT matrix cannot be inverted.
"""

from __future__ import annotations


class ConfigError(ValueError):
    """A user-facing configuration error; its message says how to fix it."""


class SingularStepError(ValueError):
    """The KKT matrix of a time step is singular or too ill-conditioned to solve."""
