"""Closure models of planar serial chains between the two grasp frames (the paper's eq. 4).

Every chain is written in one form (DESIGN, "The math"):

    T = Rot(theta0) Trans_x(a0) prod_{i=1..p} [Rot(theta_i) Trans_x(a_i)] Rot(theta_{p+1})

A revolute joint i makes ``theta_i`` a joint variable, a prismatic joint makes ``a_i`` one.  Each
remaining symbol is either an identifiable constant or fixed by convention.  In the plane a slide's
origin along its axis is arbitrary, so the naive form is over-parametrized for chains with sliding
joints; the minimal forms used here are:

=========  ==========================  ======================================================
structure  constants                   convention (fixed symbols)
=========  ==========================  ======================================================
rigid      a0, theta0, theta1          none
R          a0, a1, theta0, theta2      none (the paper's Example 1)
P          a0, theta0, theta2          theta1 = 90 deg: a0 is the slide axis' distance from
                                       frame 0, theta0 the direction of its normal
RR         a0, a1, a2, theta0, theta3  none (the paper's Example 2)
RP         a0, a1, theta0, theta3      theta2 = 90 deg: a1 is the slide axis' offset from the
                                       pivot (only a1 sin(theta2) is identifiable)
PR         a0, a2, theta0, theta3      theta1 = 90 deg, as for P
PP         theta3                      a0 = theta0 = theta1 = 0, theta2 = 90 deg: two crossed
                                       slides reach every position, only the orientation stays
=========  ==========================  ======================================================

Lengths are metres, angles radians.  The canonical form has every constant length >= 0 and every
constant angle in (-pi, pi]; :func:`equivalent_forms` lists the sign-flip symmetries.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from functools import cache, cached_property
from typing import overload

import numpy as np
from numpy.typing import ArrayLike

from .se2 import BoolArray, FloatArray, wrap_angle

STRUCTURES: tuple[str, ...] = ("", "R", "P", "RR", "RP", "PR", "PP")
"""Every supported structure; ``""`` is the rigid object (p = 0)."""

DEFAULT_CANDIDATES: tuple[str, ...] = ("", "R", "P", "RR", "RP", "PR")
"""Candidates for structure selection; PP identifies a single constant and is opt-in."""

CONST, VAR, FIXED = "const", "var", "fixed"


def parse_structure(name: str) -> str:
    """Normalize a structure name (``rigid`` -> ``""``, case-insensitive) or raise ValueError."""
    if not isinstance(name, str):
        raise TypeError(f"structure must be a string, got {type(name).__name__}")
    key = name.strip().upper()
    if key in ("RIGID", "0", "-"):
        key = ""
    if key not in STRUCTURES:
        raise ValueError(
            f"unknown structure {name!r}; expected one of: rigid, " + ", ".join(STRUCTURES[1:])
        )
    return key


def display_name(structure: str) -> str:
    """Human-readable name: ``rigid`` for the empty structure."""
    return structure or "rigid"


@dataclass(frozen=True)
class Symbol:
    """One symbol of the chain form: theta_j or a_i, and what it is in this structure."""

    name: str
    is_angle: bool
    index: int  # j of theta_j or i of a_i
    role: str  # CONST, VAR or FIXED
    fixed_value: float = 0.0


@dataclass(frozen=True)
class ChainModel:
    """The closure equations z = z(x, q) of one structure, with analytic Jacobians.

    ``x`` holds the constants in :attr:`param_names` order, ``q`` the joint variables of each
    sample in :attr:`joint_names` order, ``z`` the relative pose (x m, y m, phi rad).
    """

    structure: str
    symbols: tuple[Symbol, ...]

    @property
    def p(self) -> int:
        return len(self.structure)

    @cached_property
    def param_names(self) -> tuple[str, ...]:
        consts = [s for s in self.symbols if s.role == CONST]
        # The paper orders x as lengths first, then angles: (a0, a1, theta0, theta2).
        consts.sort(key=lambda s: (s.is_angle, s.index))
        return tuple(s.name for s in consts)

    @cached_property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(s.name for s in self.symbols if s.role == VAR)

    @cached_property
    def n_params(self) -> int:
        return len(self.param_names)

    @property
    def angle_params(self) -> BoolArray:
        """Boolean mask over :attr:`param_names`: True where the constant is an angle."""
        return np.array([n.startswith("theta") for n in self.param_names], dtype=bool)

    @property
    def angle_joints(self) -> BoolArray:
        """Boolean mask over :attr:`joint_names`: True for revolute joint variables."""
        return np.array([n.startswith("theta") for n in self.joint_names], dtype=bool)

    # -- evaluation ---------------------------------------------------------------------------

    def _prepare(self, x: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != self.n_params:
            raise ValueError(
                f"structure {display_name(self.structure)} has {self.n_params} constants "
                f"{self.param_names}, got {x.size}"
            )
        q = np.asarray(q, dtype=float)
        if q.ndim != 2 or q.shape[1] != self.p:
            if self.p > 0 and q.ndim == 1:
                q = q.reshape(-1, self.p)
            else:
                raise ValueError(f"joint variables must have shape (l, {self.p}), got {q.shape}")
        return x, q

    def _geometry(self, x: FloatArray,
                  q_planes: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray, FloatArray]:
        """Per-symbol rows over samples: lengths (p+1, l), cumulative angles (p+2, l), cos, sin."""
        n = q_planes.shape[1]
        values = np.empty((len(self.symbols), n))
        for role, column, slot, fixed_value in _cached_roles(self):
            if role == FIXED:
                values[column] = fixed_value
            elif role == CONST:
                values[column] = x[slot]
            else:
                values[column] = q_planes[slot]
        lengths = values[1::2]
        cumulative = values[0::2].copy()  # becomes Theta_i, the orientation of link i
        for i in range(1, cumulative.shape[0]):  # a handful of rows: a loop beats cumsum
            cumulative[i] += cumulative[i - 1]
        link_dir = cumulative[: self.p + 1]
        return lengths, cumulative, np.cos(link_dir), np.sin(link_dir)

    def evaluate_planes(
        self, x: FloatArray, q_planes: FloatArray
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Samples-last evaluation for the solvers: z (3, l), dz/dx (k, 3, l), dz/dq (p, 3, l).

        ``q_planes`` is the joint variables transposed, shape (p, l).  Every row is contiguous
        over the samples, which keeps the per-sample arithmetic vectorized.
        """
        lengths, cumulative, cos, sin = self._geometry(x, q_planes)
        along_x, along_y = lengths * cos, lengths * sin
        n = q_planes.shape[1]
        z = np.empty((3, n))
        z[0] = along_x.sum(axis=0)
        z[1] = along_y.sum(axis=0)
        z[2] = cumulative[-1]
        # d position / d theta_j = sum over links i >= j of a_i * perpendicular(link i)
        perp_x, perp_y = -along_y, along_x.copy()
        for i in range(self.p - 1, -1, -1):  # a handful of rows: a loop beats cumsum
            perp_x[i] += perp_x[i + 1]
            perp_y[i] += perp_y[i + 1]
        a = np.zeros((self.n_params, 3, n))
        b = np.zeros((self.p, 3, n))
        for target, column, symbol in _cached_layout(self):
            out = a if target == CONST else b
            if symbol.is_angle:
                if symbol.index <= self.p:  # the last angle turns no link
                    out[column, 0] = perp_x[symbol.index]
                    out[column, 1] = perp_y[symbol.index]
                out[column, 2] = 1.0
            else:  # d position / d a_i = direction of link i
                out[column, 0] = cos[symbol.index]
                out[column, 1] = sin[symbol.index]
        return z, a, b

    def evaluate(self, x: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray, FloatArray]:
        """z(x, q) (l, 3) with dz/dx (l, 3, n_params) and dz/dq (l, 3, p), in one pass."""
        x, q = self._prepare(x, q)
        z, a, b = self.evaluate_planes(x, np.ascontiguousarray(q.T))
        return z.T.copy(), a.transpose(2, 1, 0).copy(), b.transpose(2, 1, 0).copy()

    def predict(self, x: ArrayLike, q: ArrayLike) -> FloatArray:
        """Relative poses z for constants x and joint variables q (shape (l, p)): (l, 3)."""
        x, q = self._prepare(x, q)
        lengths, cumulative, cos, sin = self._geometry(x, np.ascontiguousarray(q.T))
        return np.stack([np.sum(lengths * cos, axis=0), np.sum(lengths * sin, axis=0),
                         cumulative[-1]], axis=1)

    def jacobians(self, x: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """dz/dx of shape (l, 3, n_params) and dz/dq of shape (l, 3, p)."""
        _, a, b = self.evaluate(x, q)
        return a, b

    # -- conventions --------------------------------------------------------------------------

    def wrap(self, x: ArrayLike) -> FloatArray:
        """Wrap the angle constants of x to (-pi, pi]."""
        x = np.array(x, dtype=float)
        mask = self.angle_params
        x[mask] = wrap_angle(x[mask])
        return x

    def flip(self, x: ArrayLike, q: ArrayLike | None,
             length_name: str) -> tuple[FloatArray, FloatArray | None]:
        """Apply the sign-flip symmetry at a constant length (same chain, other numbers)."""
        x = np.array(x, dtype=float)
        q = None if q is None else np.array(q, dtype=float)
        names = self.param_names
        joints = self.joint_names
        by_name = {s.name: s for s in self.symbols}

        def shift(name: str, delta: float, sign_only: bool = False) -> None:
            if name in names:
                k = names.index(name)
                x[k] = -x[k] if sign_only else x[k] + delta
            elif name in joints and q is not None:
                k = joints.index(name)
                q[:, k] = -q[:, k] if sign_only else q[:, k] + delta

        i = by_name[length_name].index
        shift(length_name, 0.0, sign_only=True)
        shift(f"theta{i}", np.pi)  # theta_i is never fixed where a_i is a constant
        j = i + 1
        while True:
            theta = by_name[f"theta{j}"]
            if theta.role != FIXED:
                shift(theta.name, -np.pi)
                break
            # theta_j is fixed: the half-turn carries on and flips the next length instead.
            shift(f"a{j}", 0.0, sign_only=True)
            j += 1
        return self.wrap(x), q

    @overload
    def canonical(self, x: ArrayLike, q: None = None) -> tuple[FloatArray, None]: ...

    @overload
    def canonical(self, x: ArrayLike, q: ArrayLike) -> tuple[FloatArray, FloatArray]: ...

    def canonical(self, x: ArrayLike,
                  q: ArrayLike | None = None) -> tuple[FloatArray, FloatArray | None]:
        """Canonical form of (x, q): constant lengths >= 0, constant angles in (-pi, pi]."""
        y = np.array(x, dtype=float)
        for name in self.param_names:
            if name.startswith("a") and y[self.param_names.index(name)] < 0:
                y, q = self.flip(y, q, name)
        y = self.wrap(y)
        if q is None:
            return y, None
        qs = np.array(q, dtype=float)
        qs[:, self.angle_joints] = wrap_angle(qs[:, self.angle_joints])
        return y, qs

    def equivalent_forms(self, x: ArrayLike) -> list[FloatArray]:
        """Every sign-flip variant of x describing the same chain (including x itself)."""
        lengths = [n for n in self.param_names if n.startswith("a")]
        forms = []
        for subset in itertools.product((False, True), repeat=len(lengths)):
            y = np.array(x, dtype=float)
            for name, do in zip(lengths, subset, strict=True):
                if do:
                    y, _ = self.flip(y, None, name)
            forms.append(self.wrap(y))
        return forms

    def parameter_errors(
        self, estimate: ArrayLike, truth: ArrayLike, angle_scale: float = 1.0
    ) -> FloatArray:
        """Absolute error per constant (m or rad, angles modulo 2*pi), minimized over symmetries.

        ``angle_scale`` (m/rad) weighs angles against lengths when choosing the closest variant.
        """
        truth = np.asarray(truth, dtype=float)
        mask = self.angle_params
        best: FloatArray | None = None
        best_score = np.inf
        for form in self.equivalent_forms(estimate):
            err = np.abs(form - truth)
            err[mask] = np.abs(wrap_angle(form[mask] - truth[mask]))
            score = np.sum((err * np.where(mask, angle_scale, 1.0)) ** 2)
            if score < best_score:
                best, best_score = err, score
        assert best is not None  # equivalent_forms always holds the estimate itself
        return best


def symbol_slot(model: ChainModel, symbol: Symbol) -> int:
    """Index of a constant in x, or of a joint variable in q."""
    names = model.param_names if symbol.role == CONST else model.joint_names
    return names.index(symbol.name)


@cache
def _cached_roles(model: ChainModel) -> tuple[tuple[str, int, int, float], ...]:
    """(role, row among the symbols, slot in x or q, fixed value) for every symbol."""
    return tuple((s.role, k, symbol_slot(model, s) if s.role != FIXED else -1, s.fixed_value)
                 for k, s in enumerate(model.symbols))


@cache
def _cached_layout(model: ChainModel) -> tuple[tuple[str, int, Symbol], ...]:
    """(CONST or VAR, column in dz/dx or dz/dq, symbol) for every non-fixed symbol."""
    by_name = {s.name: s for s in model.symbols}
    return tuple(
        [(CONST, k, by_name[n]) for k, n in enumerate(model.param_names)]
        + [(VAR, k, by_name[n]) for k, n in enumerate(model.joint_names)]
    )


_TABLE: dict[str, tuple[tuple[str, str, float], ...]] = {
    # Symbols in chain order theta0, a0, theta1, a1, ...: (name, role, fixed value).
    "": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", CONST, 0)),
    "R": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", VAR, 0), ("a1", CONST, 0),
          ("theta2", CONST, 0)),
    "P": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", FIXED, np.pi / 2), ("a1", VAR, 0),
          ("theta2", CONST, 0)),
    "RR": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", VAR, 0), ("a1", CONST, 0),
           ("theta2", VAR, 0), ("a2", CONST, 0), ("theta3", CONST, 0)),
    "RP": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", VAR, 0), ("a1", CONST, 0),
           ("theta2", FIXED, np.pi / 2), ("a2", VAR, 0), ("theta3", CONST, 0)),
    "PR": (("theta0", CONST, 0), ("a0", CONST, 0), ("theta1", FIXED, np.pi / 2), ("a1", VAR, 0),
           ("theta2", VAR, 0), ("a2", CONST, 0), ("theta3", CONST, 0)),
    "PP": (("theta0", FIXED, 0), ("a0", FIXED, 0), ("theta1", FIXED, 0), ("a1", VAR, 0),
           ("theta2", FIXED, np.pi / 2), ("a2", VAR, 0), ("theta3", CONST, 0)),
}


@cache
def chain_model(structure: str) -> ChainModel:
    """The :class:`ChainModel` of a structure name (``""``/``"rigid"``, ``"R"``, ``"RP"``, ...)."""
    key = parse_structure(structure)
    symbols = tuple(
        Symbol(name, name.startswith("theta"),
               int(name.removeprefix("theta").removeprefix("a")), role, value)
        for name, role, value in _TABLE[key]
    )
    return ChainModel(key, symbols)
