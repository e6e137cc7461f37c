"""Error classes shared by every layer.

:class:`NumericalError` marks a result that means nothing (an unstable loop, a failed solve,
non-finite output): the CLI reports it with exit code 3; bad input is a ``ValueError`` (exit 2)."""


class NumericalError(ArithmeticError):
    """A computation that produced no meaningful result."""


class UnstableSystemError(NumericalError):
    """The vehicle or its closed loop is unstable at the requested speed."""
