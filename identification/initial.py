"""Starting points: a blind guess of the constants from the data alone, and per-sample joints.

The blind guesses are algebraic (linear least squares on a relaxation of the closure
equations), so they need no prior and no random restarts on well-excited data:

* rigid: the mean pose.
* R: position = c + u * exp(i phi) with complex constants c = a0 e^{i theta0} and
  u = a1 e^{-i theta2}: linear in (c, u).
* P: a straight-line fit to the positions; the orientation is constant.
* RR: the point position - u exp(i phi) circles c with radius a1; expanding
  |P - c - u E|^2 = a1^2 is linear in (c, u, w = c conj(u), K) once the product w is freed.
* RP: the slide axis passes at distance a1 from the pivot c: Im((P - c) conj(E) v) = -a1 with
  v = e^{i theta3}, homogeneous linear in (v, w = c v, a1).
* PR: the pivot P - u E moves on a line; for each normal direction of the line the rest is
  linear, so the direction is scanned.
* PP: the constant orientation.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .chain import ChainModel
from .se2 import FloatArray, wrap_angle

HALF_PI = np.pi / 2


def circular_mean(angles: FloatArray) -> float:
    return float(np.arctan2(np.mean(np.sin(angles)), np.mean(np.cos(angles))))


def _polar(c: complex) -> tuple[float, float]:
    return float(abs(c)), float(np.angle(c))


def _line_fit(points: FloatArray) -> tuple[float, float]:
    """Best line through 2-D points: (a0, theta0) of the foot of the perpendicular from 0."""
    centre = points.mean(axis=0)
    _, _, vt = np.linalg.svd(points - centre, full_matrices=False)
    direction = vt[0]
    normal = np.array([-direction[1], direction[0]])
    offset = float(centre @ normal)
    if offset < 0:
        normal, offset = -normal, -offset
    return offset, float(np.arctan2(normal[1], normal[0]))


def _least_squares(m: FloatArray, rhs: FloatArray) -> FloatArray:
    """Tall linear least squares through the normal equations (many rows, a few columns)."""
    scale = np.sqrt(np.einsum("ij,ij->j", m, m)) + 1e-300  # columns to unit norm
    ms = m / scale
    sol = np.linalg.lstsq(ms.T @ ms, ms.T @ rhs, rcond=None)[0]
    return sol / scale


def blind_guess(model: ChainModel, z: FloatArray) -> FloatArray:
    """A data-driven first guess of the constants (canonical form)."""
    pos = z[:, 0] + 1j * z[:, 1]
    phi = z[:, 2]
    e = np.exp(1j * phi)
    s = model.structure
    if s == "":
        a0, t0 = _polar(complex(np.mean(pos)))
        x = [a0, t0, circular_mean(phi - t0)]
    elif s == "R":
        m = np.stack([np.ones_like(e), e], axis=1)
        (c, u), *_ = np.linalg.lstsq(m, pos, rcond=None)
        a0, t0 = _polar(c)
        a1, minus_t2 = _polar(u)
        x = [a0, a1, t0, -minus_t2]
    elif s == "P":
        a0, t0 = _line_fit(z[:, :2])
        x = [a0, t0, circular_mean(phi - t0 - HALF_PI)]
    elif s == "RR":
        q = pos * np.conj(e)
        # columns stored as contiguous rows: the normal equations' products run over them
        m = np.stack([2 * pos.real, 2 * pos.imag, 2 * q.real, 2 * q.imag,
                      -2 * e.real, -2 * e.imag, np.ones_like(phi)]).T
        sol = _least_squares(m, np.abs(pos) ** 2)
        c = sol[0] + 1j * sol[1]
        u = sol[2] + 1j * sol[3]
        a1 = float(np.sqrt(max(sol[6] + abs(c) ** 2 + abs(u) ** 2, 0.0)))
        a0, t0 = _polar(c)
        a2, minus_t3 = _polar(u)
        x = [a0, a1, a2, t0, -minus_t3]
    elif s == "RP":
        q = pos * np.conj(e)
        m = np.stack([q.imag, q.real, np.sin(phi), -np.cos(phi), np.ones_like(phi)], axis=1)
        _, _, vt = np.linalg.svd(m, full_matrices=False)
        vx, vy, wx, wy, a1 = vt[-1]
        v = vx + 1j * vy
        scale = abs(v) if abs(v) > 0 else 1.0
        v, w, a1 = v / scale, (wx + 1j * wy) / scale, a1 / scale
        a0, t0 = _polar(w * np.conj(v))
        x = [a0, a1, t0, float(np.angle(v))]
    elif s == "PR":
        x = _pr_guess(pos, e)
    elif s == "PP":
        x = [circular_mean(phi - HALF_PI)]
    else:  # pragma: no cover - chain_model validated the name
        raise ValueError(s)
    xc, _ = model.canonical(np.asarray(x, dtype=float))
    return xc


PR_SCAN_POINTS = 91
"""Directions of the slide's normal scanned over [0, pi) by the PR guess (2 degrees apart)."""

PR_REFINE_POINTS = 21
"""Directions per refinement of the PR scan, spread over two of the previous spacings."""

PR_REFINE_LEVELS = 4
"""Refinements of the PR scan, each ten times finer: 2 deg / 10^4, about 4 microradians, far
below what the solver that follows needs."""


def _pr_costs(pos: np.ndarray, e: np.ndarray, nu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Least-squares cost (g,) and solution (g, 3) of the PR relaxation for each direction nu.

    For a slide normal n = e^{i nu}, Re((P - u E) conj(n)) = d is linear in (Re u, Im u, d).
    """
    n = np.exp(-1j * nu)[:, None]  # conj(n), (g, 1)
    en = e[None, :] * n
    m = np.stack([en.real, -en.imag, np.ones_like(en.real)], axis=2)  # (g, l, 3)
    rhs = (pos[None, :] * n).real  # (g, l)
    gram = np.einsum("gli,glj->gij", m, m)
    proj = np.einsum("gli,gl->gi", m, rhs)
    sol = np.einsum("gij,gj->gi", np.linalg.pinv(gram), proj)
    cost = np.einsum("gl,gl->g", rhs, rhs) - np.einsum("gi,gi->g", proj, sol)
    return cost, sol


def _pr_guess(pos: np.ndarray, e: np.ndarray) -> list[float]:
    """The PR guess: scan the slide's normal direction, then refine the best one."""
    grid = np.linspace(0.0, np.pi, PR_SCAN_POINTS, endpoint=False)
    spacing = grid[1] - grid[0]
    cost, sol = _pr_costs(pos, e, grid)
    nu = float(grid[int(np.argmin(cost))])
    for _ in range(PR_REFINE_LEVELS):
        grid = nu + np.linspace(-spacing, spacing, PR_REFINE_POINTS)
        spacing /= (PR_REFINE_POINTS - 1) / 2
        cost, sol = _pr_costs(pos, e, grid)
        k = int(np.argmin(cost))
        nu = float(grid[k])
    ux, uy, d = sol[k]
    a2, minus_t3 = _polar(complex(ux, uy))
    return [float(d), a2, nu, -minus_t3]


def initial_joints(model: ChainModel, x: FloatArray, z: FloatArray) -> FloatArray:
    """Per-sample joint variables that fit z given the constants x (a closed-form first guess).

    Revolute joints take the orientation equation as exact, prismatic ones the projection of
    the position onto the slide axis; the solver refines them jointly with x afterwards.
    """
    names = dict(zip(model.param_names, x, strict=True))
    pos = z[:, :2]
    phi = z[:, 2]
    l = z.shape[0]

    def e(angle: ArrayLike) -> FloatArray:
        angle = np.asarray(angle, dtype=float)
        return np.stack([np.cos(angle), np.sin(angle)], axis=-1)

    s = model.structure
    if s == "":
        return np.zeros((l, 0))
    t0 = names.get("theta0", 0.0)
    base = names.get("a0", 0.0) * e(t0)
    if s == "R":
        q = wrap_angle(phi - t0 - names["theta2"])[:, None]
    elif s == "P":
        q = np.sum((pos - base) * e(t0 + HALF_PI), axis=1)[:, None]
    elif s == "RR":
        total = phi - t0 - names["theta3"]
        elbow = pos - base - names["a2"] * e(t0 + total)
        t1 = wrap_angle(np.arctan2(elbow[:, 1], elbow[:, 0]) - t0)
        q = np.stack([t1, wrap_angle(total - t1)], axis=1)
    elif s == "RP":
        link = phi - HALF_PI - names["theta3"]
        slide = np.sum((pos - base - names["a1"] * e(link)) * e(link + HALF_PI), axis=1)
        q = np.stack([wrap_angle(link - t0), slide], axis=1)
    elif s == "PR":
        t2 = wrap_angle(phi - t0 - HALF_PI - names["theta3"])
        pivot = pos - names["a2"] * e(phi - names["theta3"])
        slide = np.sum((pivot - base) * e(t0 + HALF_PI), axis=1)
        q = np.stack([slide, t2], axis=1)
    elif s == "PP":
        q = pos.copy()
    else:  # pragma: no cover
        raise ValueError(s)
    return np.asarray(q, dtype=float)
