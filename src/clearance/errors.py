"""Errors raised by clearance.

Every failure a user can cause is a :class:`ClearanceError` subclass with a one-line
message of the form "expected ..., got ...". The CLI turns them into one line on stderr
and the documented exit code (``exit_code``), never a traceback.

This module imports nothing, so every layer (``stats`` included) may use it.
"""

from __future__ import annotations

#: Exit codes of the command-line tool (documented in README).
EXIT_APPROVE = 0
EXIT_REJECT = 1
EXIT_BAD_INPUT = 2
EXIT_CONTINUE = 3
EXIT_RUNTIME_FAILURE = 4


class ClearanceError(Exception):
    """Base class of every error clearance raises on purpose."""

    exit_code = EXIT_RUNTIME_FAILURE


class InvalidInputError(ClearanceError, ValueError):
    """A value given by the user is outside its domain (exit code 2)."""

    exit_code = EXIT_BAD_INPUT


class ConfigError(InvalidInputError):
    """A configuration file (TOML spec, condition distribution) is malformed."""


class ControllerLoadError(InvalidInputError):
    """A controller specification cannot be resolved or does not fit the environment."""


class IsolationError(ConfigError):
    """``--require-isolation`` on a system whose kernel does not give user code the whole box."""


class DomainError(ConfigError):
    """A domain broke its protocol while running: an observation of the wrong shape, a record
    that is not numbers, a reward that is not a finite number, an ``outcome()`` that raised
    (exit code 2: the plug-in is at fault, not the controller; nothing is recorded for it)."""


class LedgerError(InvalidInputError):
    """A ledger cannot be opened, is not a clearance ledger, or does not match a resume."""


class VerificationFailed(ClearanceError):
    """A signed verdict that does not hold: its signature, a subject file, or the ledger it names
    (``clearance verify``, exit code 1: the pipeline must not deploy)."""

    exit_code = EXIT_REJECT


class RuntimeFailure(ClearanceError, RuntimeError):
    """Something failed while running a campaign (exit code 4)."""

    exit_code = EXIT_RUNTIME_FAILURE


def expected(what: str, got: object) -> str:
    """Format the house error message: ``expected <what>, got <got!r>``."""
    return f"expected {what}, got {got!r}"
