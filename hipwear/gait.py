"""Gait profiles (load and joint angles over one cycle), head rotation and angular velocity.

Sources: model.md 8.1 (twin-peak load), 8.2 (Leeds ProSim), 8.3 (ISO 14242-1 walking), 1.4 (head
frame H, ``Q = Rx(FE) Rz(AA) Ry(IE)``, angular velocity) and 1.1 (cup frame C: x lateral,
y superior, z posterior; spherical angles with polar axis z).

Profile CSV format (built-in files in ``assets/gait/``, user files anywhere)
---------------------------------------------------------------------------
* Lines starting with ``#`` are comments; blank lines are skipped.  An optional comment
  ``# period_s = 1.2`` sets the cycle period in s (default 1.0 s, range 0.1 to 10 s).
* The first other line is the header; it must name exactly the columns ``t,Fx,Fy,Fz,FE,AA,IE``
  in any order (case-sensitive; unknown or repeated columns are refused, so that a misspelt
  column is never silently ignored).
* ``t`` in s; ``Fx, Fy, Fz`` in N (force applied to the head by the femur, cup frame C);
  ``FE, AA, IE`` in deg (flexion, abduction, internal rotation positive; right hip).
* Rows cover one cycle: ``t`` starts at 0, increases strictly and stays below the period.  A final
  closing row at ``t = period`` is accepted if it repeats row 1 (within the tolerances below) and
  is then dropped.
* Checks: every cell a finite number; at least 8 rows; ``|F| <= 20 kN``; ``Fy > 0`` on every row
  (the head must be pressed into the cup at every instant: the film cannot pull); peak
  ``|F| >= 10 N`` (catches loads written in kN); ``|angle| <= 90 deg``.  Periodicity: the jump from
  the last row back to row 1 may not exceed ``max(tol, 1.5 r dt_wrap)`` in any column, with tol
  5 % of the peak ``|F|`` for loads and 1 deg for angles, r the column's largest rate of change
  between consecutive rows (rows 2 to n-1) and ``dt_wrap = period - t_last``: no faster than the
  profile changes elsewhere (a coarse but smooth table passes, a drifting or truncated one does
  not).  The interpolated ``Fy`` may not overshoot to <= 0 between rows.

Errors are :class:`InvalidProfileError` naming the file, the data row (1-based: the first row
after the header is row 1, the header not counted) with its file line, and the column; no profile
is built unless every check passes.  Interpolation: one periodic cubic spline through the rows
plus row 1 repeated at ``t = period``; angle rates are its analytic derivative.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import InitVar, dataclass, field
from pathlib import Path

import numpy as np
import numpy.typing as npt
from scipy.interpolate import CubicSpline, PchipInterpolator

from ._data import ASSETS_DIR
from ._gait_csv import PROFILE_COLUMNS, check_interpolated_load, parse_csv, validated_table
from .errors import InvalidParameterError, InvalidProfileError

__all__ = [
    "BUILTIN_PROFILES",
    "PROFILE_COLUMNS",
    "GaitProfile",
    "InvalidProfileError",
    "builtin_profile_table",
    "cup_point_on_head",
    "head_grid_angles",
    "head_point_in_cup",
    "load_profile",
    "rotation_matrix",
    "twin_peak_load",
    "write_builtin_profiles",
]

FloatArray = npt.NDArray[np.float64]

BUILTIN_PROFILES = ("prosim", "iso14242")
GAIT_DIR = ASSETS_DIR / "gait"

# model.md 8.1: knots of the shared twin-peak load (s, N)
LOAD_KNOTS_T = (0.00, 0.04, 0.08, 0.12, 0.20, 0.31, 0.42, 0.50, 0.56, 0.62, 1.00)
LOAD_KNOTS_F = (300.0, 1200.0, 2450.0, 3000.0, 2300.0, 1500.0, 2300.0, 3000.0, 1650.0, 300.0, 300.0)

_BUILTIN_TITLES = {
    "prosim": ("Leeds ProSim hip simulator (paper's case)", "8.2"),
    "iso14242": ("ISO 14242-1 walking cycle", "8.3"),
}


# ----------------------------------------------------------------------------- built-in profiles


def twin_peak_load(t: npt.ArrayLike) -> FloatArray:
    """Return the shared twin-peak vertical load of model.md 8.1 (N), period 1 s.

    PCHIP through the knots, made periodic by repeating the knots one period either side, so the
    slope at heel strike (t = 0) is 0, continuous with the 300 N swing phase on [0.62, 1.0] s.
    (A plain non-periodic PCHIP has the one-sided end slope 18125 N/s at t = 0, a kink; it gives the
    same values at the model.md 8.2 table times but a mean of 1360.8 N instead of 1358.4 N.)

    Parameters
    ----------
    t : array_like
        Time (s), any real value (wrapped into [0, 1)).
    """
    tk, fk = np.asarray(LOAD_KNOTS_T), np.asarray(LOAD_KNOTS_F)
    t_ext = np.concatenate([tk[:-1] - 1.0, tk, tk[1:] + 1.0])
    f_ext = np.concatenate([fk[:-1], fk, fk[1:]])
    return np.asarray(PchipInterpolator(t_ext, f_ext)(np.mod(t, 1.0)), dtype=float)


def builtin_profile_table(name: str, n_rows: int = 400) -> FloatArray:
    """Return the analytic table of a built-in profile, columns ``PROFILE_COLUMNS``.

    Parameters
    ----------
    name : {"prosim", "iso14242"}
        Leeds ProSim (model.md 8.2: FE = 7.5 + 22.5 cos 2 pi t, IE = 10 sin 2 pi t, AA = 0) or
        ISO 14242-1 walking (model.md 8.3); both carry the load of model.md 8.1 along +y.
    n_rows : int
        Rows at ``t = k / n_rows`` s, k = 0..n_rows-1 (period 1 s).

    Returns
    -------
    ndarray, shape (n_rows, 7)
        t (s), Fx, Fy, Fz (N), FE, AA, IE (deg).
    """
    t = np.arange(n_rows) / n_rows
    w = 2.0 * np.pi
    if name == "prosim":
        angles = [7.5 + 22.5 * np.cos(w * t), 0.0 * t, 10.0 * np.sin(w * t)]
    elif name == "iso14242":
        angles = [
            3.5 + 21.5 * np.cos(w * t),
            1.5 - 5.5 * np.cos(w * (t - 0.18)),
            -4.0 + 6.0 * np.cos(w * (t - 0.30)),
        ]
    else:
        raise InvalidProfileError(f"unknown built-in profile {name!r}; valid: {', '.join(BUILTIN_PROFILES)}")
    return np.column_stack([t, 0.0 * t, twin_peak_load(t), 0.0 * t, *angles])


def _builtin_csv_text(name: str, n_rows: int) -> str:
    title, section = _BUILTIN_TITLES[name]
    lines = [
        f"# hipwear built-in gait profile '{name}': {title}; reconstruction, not digitised curves",
        f"# source: model.md 8.1 (twin-peak load, periodic PCHIP) and {section} (angles); generated by",
        "# hipwear.gait.write_builtin_profiles(); do not edit by hand",
        "# units: t s; Fx Fy Fz N (force on the head, cup frame: x lateral, y superior, z posterior);",
        "# FE AA IE deg (flexion, abduction, internal rotation positive; right hip)",
        "# period_s = 1.0",
        ",".join(PROFILE_COLUMNS),
    ]
    lines += [
        ",".join(f"{v:.6f}" for v in row) for row in np.round(builtin_profile_table(name, n_rows), 6) + 0.0
    ]
    return "\n".join(lines) + "\n"


def write_builtin_profiles(folder: str | Path | None = None, n_rows: int = 400) -> list[Path]:
    """Write ``prosim.csv`` and ``iso14242.csv`` (regenerates the shipped files).

    Parameters
    ----------
    folder : path, optional
        Target folder (created if needed); default the repository's ``assets/gait``.
    n_rows : int
        Rows per cycle; 400 (2.5 ms spacing) reproduces the analytic curves through the periodic
        spline to about 1e-6 deg and 0.32 N (200 rows: 1.3 N, from the jump of F'' at t = 0).

    Returns
    -------
    list of Path
        The files written.
    """
    out_dir = Path(folder) if folder is not None else GAIT_DIR
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = [out_dir / f"{name}.csv" for name in BUILTIN_PROFILES]
    for name, path in zip(BUILTIN_PROFILES, paths, strict=True):
        path.write_text(_builtin_csv_text(name, n_rows), encoding="utf-8")
    return paths


# ----------------------------------------------------------------------------- rotations


def _elementary(axis: int, angle: FloatArray) -> FloatArray:
    """Right-handed rotation about cup axis ``axis`` (0 x, 1 y, 2 z), shape (..., 3, 3)."""
    i, j = ((1, 2), (2, 0), (0, 1))[axis]
    r = np.zeros((*angle.shape, 3, 3))
    r[..., axis, axis] = 1.0
    r[..., i, i] = r[..., j, j] = np.cos(angle)
    r[..., i, j] = -np.sin(angle)
    r[..., j, i] = np.sin(angle)
    return r


def rotation_matrix(angles: npt.ArrayLike) -> FloatArray:
    """Return ``Q = Rx(FE) Rz(AA) Ry(IE)`` (model.md 1.4), right-handed elementary rotations.

    ``angles`` (..., 3) are FE, AA, IE (rad); returns the head-to-cup rotation (..., 3, 3),
    ``r_hat_C = Q r_hat_H``.
    """
    a = np.asarray(angles, dtype=float)
    return _elementary(0, a[..., 0]) @ _elementary(2, a[..., 1]) @ _elementary(1, a[..., 2])


def head_point_in_cup(q: npt.ArrayLike, r_hat_head: npt.ArrayLike) -> FloatArray:
    """Map head-frame directions to the cup frame, ``r_hat_C = Q r_hat_H`` (model.md 1.4).

    ``q`` (3, 3) is the rotation at one instant (:meth:`GaitProfile.rotation`); ``r_hat_head``
    (3, ...) holds head-frame components with any trailing grid shape; returns shape (3, ...).
    """
    return np.tensordot(np.asarray(q, dtype=float), np.asarray(r_hat_head, dtype=float), axes=1)


def cup_point_on_head(q: npt.ArrayLike, r_hat_cup: npt.ArrayLike) -> FloatArray:
    """Map cup-frame directions to the head frame, ``r_hat_H = Q^T r_hat_C`` (model.md 2, d_h).

    ``q`` (3, 3) is the rotation at one instant; ``r_hat_cup`` (3, ...) holds cup-frame components
    (e.g. ``CupGrid.r_hat``); returns shape (3, ...), to sample the head wear map at.
    """
    return np.tensordot(np.asarray(q, dtype=float).T, np.asarray(r_hat_cup, dtype=float), axes=1)


def head_grid_angles(r_hat_head: npt.ArrayLike) -> tuple[FloatArray, FloatArray]:
    """Return the head-grid spherical angles of head-frame directions (model.md 1.1 and 2).

    Same convention as the cup grid (polar axis z): ``r = (sin th cos ph, sin th sin ph, cos th)``.

    Parameters
    ----------
    r_hat_head : array_like, shape (3, ...)
        Directions (need not be exactly unit length).

    Returns
    -------
    theta_h : ndarray, shape (...)
        Polar angle in [0, pi] (rad).
    phi_h : ndarray, shape (...)
        Azimuth in [0, 2 pi) (rad); the head grid is periodic in phi_H.
    """
    r = np.asarray(r_hat_head, dtype=float)
    theta = np.arctan2(np.hypot(r[0], r[1]), r[2])
    phi = np.mod(np.arctan2(r[1], r[0]), 2.0 * np.pi)
    phi = np.where(phi >= 2.0 * np.pi, 0.0, phi)  # mod of a tiny negative number rounds up to 2 pi
    return theta, phi


# ----------------------------------------------------------------------------- the profile


@dataclass(frozen=True, eq=False)
class GaitProfile:
    """One gait cycle: load and joint angles, interpolated periodically (model.md 8, 1.4).

    The constructor validates (rules in the module docstring) and drops a closing row at
    ``t = period``; :func:`load_profile` builds one from a CSV file or a built-in name.

    Parameters
    ----------
    t : array_like, shape (n,)
        Row times (s), ``0 = t_0 < ... < t_{n-1} < period``.
    force : array_like, shape (n, 3)
        Force on the head, cup frame (N).
    angles_deg : array_like, shape (n, 3)
        FE, AA, IE (deg).
    period : float
        Cycle period (s).
    name : str
        Profile name.
    source : str
        Where it came from (file path), used in messages.
    file_lines : sequence of int, optional
        File line of each row, for messages (init only).

    Notes
    -----
    All evaluators take a time ``t`` (s; any real, wrapped into the period) as a scalar or an
    array of shape (m,) and stack time first: ``load`` (m, 3), ``angles`` (m, 3), ``rotation``
    (m, 3, 3), ``angular_velocity`` (m, 3); a scalar drops the leading axis.
    """

    t: FloatArray = field(repr=False)
    force: FloatArray = field(repr=False)
    angles_deg: FloatArray = field(repr=False)
    period: float = 1.0
    name: str = "custom"
    source: str = "<arrays>"
    file_lines: InitVar[Sequence[int] | None] = None
    _spline: CubicSpline = field(init=False, repr=False)

    def __post_init__(self, file_lines: Sequence[int] | None) -> None:
        t = np.asarray(self.t, dtype=float)
        force = np.asarray(self.force, dtype=float)
        angles = np.asarray(self.angles_deg, dtype=float)
        if t.ndim != 1 or force.shape != (t.size, 3) or angles.shape != (t.size, 3):
            raise InvalidProfileError(
                f"{self.source}: shapes t {t.shape}, force {force.shape}, angles {angles.shape}; "
                "need (n,), (n, 3), (n, 3)"
            )
        period = float(self.period)
        table = validated_table(np.column_stack([t, force, angles]), period, self.source, file_lines)
        knots = np.append(table[:, 0], period)
        y = np.column_stack([table[:, 1:4], np.radians(table[:, 4:])])
        spline = CubicSpline(knots, np.vstack([y, y[:1]]), bc_type="periodic")
        check_interpolated_load(spline, knots, self.source, file_lines)
        table.setflags(write=False)
        for key, value in (("t", table[:, 0]), ("force", table[:, 1:4]), ("angles_deg", table[:, 4:])):
            object.__setattr__(self, key, value)
        object.__setattr__(self, "period", period)
        object.__setattr__(self, "_spline", spline)

    def _eval(self, t: npt.ArrayLike, nu: int = 0) -> FloatArray:
        return np.asarray(self._spline(np.asarray(t, dtype=float), nu), dtype=float)

    def load(self, t: npt.ArrayLike) -> FloatArray:
        """Return the force on the head F(t) (N), shape (3,) or (m, 3), cup frame."""
        return self._eval(t)[..., :3]

    def angles(self, t: npt.ArrayLike) -> FloatArray:
        """Return (FE, AA, IE)(t) (rad), shape (3,) or (m, 3)."""
        return self._eval(t)[..., 3:]

    def angle_rates(self, t: npt.ArrayLike) -> FloatArray:
        """Return (FE', AA', IE')(t) (rad/s) from the spline derivative, shape (3,) or (m, 3)."""
        return self._eval(t, 1)[..., 3:]

    def rotation(self, t: npt.ArrayLike) -> FloatArray:
        """Return Q(t) = Rx(FE) Rz(AA) Ry(IE) (model.md 1.4), shape (3, 3) or (m, 3, 3)."""
        return rotation_matrix(self.angles(t))

    def angular_velocity(self, t: npt.ArrayLike, kinematics: str = "exact") -> FloatArray:
        """Return the head's angular velocity relative to the cup (rad/s, cup frame; model.md 1.4).

        Parameters
        ----------
        t : float or array_like, shape (m,)
            Time (s).
        kinematics : {"exact", "fixed_axes"}
            ``exact``: omega = FE' e_x + AA' Rx(FE) e_z + IE' Rx(FE) Rz(AA) e_y, the axial vector of
            dQ/dt Q^T.  ``fixed_axes``: omega = (FE', IE', AA'), the paper's probable form; it
            differs by about sin(FE) IE' in omega_z.

        Returns
        -------
        ndarray, shape (3,) or (m, 3)
        """
        rates = self.angle_rates(t)
        d_fe, d_aa, d_ie = rates[..., 0], rates[..., 1], rates[..., 2]
        if kinematics == "fixed_axes":
            return np.stack([d_fe, d_ie, d_aa], axis=-1)
        if kinematics != "exact":
            raise InvalidParameterError(f"kinematics must be one of exact, fixed_axes, got {kinematics!r}")
        a = self.angles(t)
        cf, sf, ca, sa = np.cos(a[..., 0]), np.sin(a[..., 0]), np.cos(a[..., 1]), np.sin(a[..., 1])
        return np.stack([d_fe - d_ie * sa, -d_aa * sf + d_ie * ca * cf, d_aa * cf + d_ie * ca * sf], axis=-1)

    def sample(self, n_steps: int, kinematics: str = "exact") -> dict[str, FloatArray]:
        """Sample the cycle at ``t_k = k / n_steps * period``, k = 0..n_steps-1.

        Parameters
        ----------
        n_steps : int
            Time steps per cycle (model.md 8: 100).
        kinematics : {"exact", "fixed_axes"}
            See :meth:`angular_velocity`.

        Returns
        -------
        dict
            ``t`` (n,) s; ``F`` (n, 3) N; ``angles`` (n, 3) rad; ``Q`` (n, 3, 3);
            ``omega`` (n, 3) rad/s.
        """
        if isinstance(n_steps, bool) or not isinstance(n_steps, (int, np.integer)) or n_steps < 1:
            raise InvalidParameterError(f"n_steps must be a positive integer, got {n_steps!r}")
        t = np.arange(n_steps) / n_steps * self.period
        out = {"t": t, "F": self.load(t), "angles": self.angles(t), "Q": self.rotation(t)}
        return out | {"omega": self.angular_velocity(t, kinematics)}


def load_profile(path_or_name: str | Path) -> GaitProfile:
    """Load a gait profile: a built-in name (``"prosim"``, ``"iso14242"``) or a CSV path.

    Built-ins are read from the repository's ``assets/gait/`` (see :mod:`hipwear._data`).  The CSV
    format and the checks are described in the module docstring.

    Raises
    ------
    InvalidProfileError
        A missing or malformed file, naming the file, the data row and the column.
    """
    if isinstance(path_or_name, str) and path_or_name in BUILTIN_PROFILES:
        path, name = GAIT_DIR / f"{path_or_name}.csv", path_or_name
    else:
        path = Path(path_or_name)
        name = path.stem
    if not path.is_file() and path_or_name in BUILTIN_PROFILES:
        # the package without the repository's assets/ (a copy of hipwear/ or a non-editable wheel)
        raise InvalidProfileError(
            f"built-in gait profile {path_or_name!r} not found at {path}: hipwear reads its built-in "
            "profiles from the repository's top-level assets/gait/ folder; install with "
            "'pip install -e .' from a checkout"
        )
    if not path.is_file():
        raise InvalidProfileError(
            f"gait profile {str(path_or_name)!r} is neither a built-in ({', '.join(BUILTIN_PROFILES)}) "
            f"nor an existing file (looked at {path})"
        )
    table, period, lines = parse_csv(path)
    return GaitProfile(table[:, 0], table[:, 1:4], table[:, 4:], period, name, str(path), lines)
