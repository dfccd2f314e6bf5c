"""Named exceptions of hipwear.

Every error a user can trigger with bad input is a ``ValueError`` subclass whose message
names the parameter, its valid range and its unit; numerical failures carry what went wrong.
"""

from __future__ import annotations

from typing import Any

__all__ = [
    "ConvergenceError",
    "FilmCollapseError",
    "InvalidParameterError",
    "InvalidProfileError",
    "ResultsFileError",
    "SimulationError",
]


class InvalidParameterError(ValueError):
    """A parameter is missing, non-numeric, out of range or inconsistent with another."""


class InvalidProfileError(InvalidParameterError):
    """A gait profile (CSV file or arrays) is malformed or physically implausible.

    The message names the file, the 1-based data row (with its file line) and the column.
    """


class ConvergenceError(RuntimeError):
    """An iterative solve did not reach its tolerance.

    Parameters
    ----------
    message
        What failed, with the achieved residuals.
    result
        The last iterate (a solver-specific result object), kept so nothing computed is lost.
    """

    def __init__(self, message: str, result: Any = None) -> None:
        super().__init__(message)
        self.result = result


class FilmCollapseError(ConvergenceError):
    """The film thickness reached zero: no discrete film solution exists without the floor.

    Raised instead of returning a wrong film (model.md section 11, item 2: the solution branch
    ends in a fold on coarse grids when the boundary-film floor is off).
    """


class SimulationError(ConvergenceError):
    """A wear simulation stopped: a cycle did not converge or become periodic, or a value was NaN.

    ``.result`` is the list of :class:`hipwear.simulation.Snapshot` completed before the failure
    (nothing computed is lost; the results file, if any, holds the same updates).
    """


class ResultsFileError(InvalidParameterError):
    """A results file is missing, unreadable, of another schema version, or cannot be written."""
