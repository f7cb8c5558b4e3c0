"""3D Euler-Bernoulli beam model of the box girder (paper 2.2, Table 2), over 1 to 3 spans.

Degrees of freedom per node, in this order (see docs/physics.md for the sign conventions):

``v``   lateral displacement of the shear centre [m],
``v'``  lateral slope dv/dx [-],
``w``   vertical displacement of the shear centre, downward positive [m],
``w'``  vertical slope dw/dx [-],
``t``   torsion angle theta [rad]; a deck point at lateral offset y moves down by ``y * theta``
        and a point at height h above the shear centre moves laterally by ``h * theta``.

The model is built from parts: the element matrices; the mesh (``n_elements`` equal elements
per span, so every support is a node); the supports as data (:class:`Support`: a fork support
fixes v, w and theta at its node, slopes stay free and, over an interior pier, continuous); the
assembly; the modes and Rayleigh damping; and the observation points (:class:`ObservationPoint`,
the mid-span of every span) where the results are reported. Hermite cubics for bending, linear
interpolation for torsion, consistent mass matrices (translational and polar).
The module returns matrices, mode shapes and load/shape interpolation; it knows no solver.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.linalg

from simcore.config import BridgeConfig
from simcore.vocabulary import ModeKind

DOFS_PER_NODE = 5
V, DV, W, DW, T = range(DOFS_PER_NODE)


def _bending_stiffness(ei: float, le: float) -> np.ndarray:
    """Hermite beam bending stiffness for (u1, u1', u2, u2') [N/m, N, N m]."""
    l2 = le * le
    return (ei / le**3) * np.array(
        [[12, 6 * le, -12, 6 * le], [6 * le, 4 * l2, -6 * le, 2 * l2],
         [-12, -6 * le, 12, -6 * le], [6 * le, 2 * l2, -6 * le, 4 * l2]]
    )


def _bending_mass(m: float, le: float) -> np.ndarray:
    """Consistent Hermite mass for (u1, u1', u2, u2') with mass per length m [kg/m]."""
    l2 = le * le
    return (m * le / 420.0) * np.array(
        [[156, 22 * le, 54, -13 * le], [22 * le, 4 * l2, 13 * le, -3 * l2],
         [54, 13 * le, 156, -22 * le], [-13 * le, -3 * l2, -22 * le, 4 * l2]]
    )


def hermite(xi: np.ndarray, le: float | np.ndarray
            ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Hermite shape functions and their x-derivatives at local coordinate ``xi`` in [0, 1].

    ``le`` is the element length [m], one for all points or one per point (``xi``'s shape).
    Returns arrays of shape ``xi.shape + (4,)`` for N, dN/dx and d2N/dx2, ordered like the
    element's (u1, u1', u2, u2').
    """
    x = np.asarray(xi, dtype=float)[..., None]
    le = np.asarray(le, dtype=float)[..., None]
    n = np.concatenate(
        [1 - 3 * x**2 + 2 * x**3, le * (x - 2 * x**2 + x**3), 3 * x**2 - 2 * x**3,
         le * (-(x**2) + x**3)], axis=-1)
    dn = np.concatenate(
        [(-6 * x + 6 * x**2) / le, 1 - 4 * x + 3 * x**2, (6 * x - 6 * x**2) / le,
         -2 * x + 3 * x**2], axis=-1)
    ddn = np.concatenate(
        [(-6 + 12 * x) / le**2, (-4 + 6 * x) / le, (6 - 12 * x) / le**2, (-2 + 6 * x) / le],
        axis=-1)
    return n, dn, ddn


@dataclass(frozen=True)
class Modes:
    """Undamped modes, mass-normalised (Phi^T M Phi = I)."""

    frequencies_hz: np.ndarray  #: (n_modes,)
    shapes: np.ndarray  #: (n_free_dofs, n_modes)
    kinds: tuple[ModeKind, ...]  #: dominant motion of each mode by kinetic-energy share
    damping_ratios: np.ndarray  #: (n_modes,) from the Rayleigh damping of the bridge

    @property
    def omegas(self) -> np.ndarray:
        """Circular frequencies [rad/s]."""
        return 2 * np.pi * self.frequencies_hz

    def by_kind(self) -> dict[str, list[float]]:
        """Frequencies [Hz] grouped by kind."""
        out: dict[str, list[float]] = {"vertical": [], "lateral": [], "torsional": []}
        for f, kind in zip(self.frequencies_hz, self.kinds, strict=True):
            out[kind].append(float(f))
        return out


@dataclass(frozen=True)
class PointShapes:
    """Generalised displacements interpolated at moving points.

    Each array maps free DOFs to the value at the points: shape ``points.shape + (n_free,)``.
    Contracted with a mode-shape matrix they give modal shape values at the points.
    """

    w: np.ndarray  #: vertical displacement of the shear centre
    w_xx: np.ndarray  #: curvature d2w/dx2 (for convective terms)
    v: np.ndarray  #: lateral displacement of the shear centre
    theta: np.ndarray  #: torsion angle


@dataclass(frozen=True)
class Support:
    """A support of the girder: the DOFs it fixes at its node."""

    x_m: float  #: position along the girder [m]
    node: int  #: FE node at ``x_m``
    #: Fixed DOFs of the node; a fork support (the default) fixes v, w and theta.
    fixed: tuple[int, ...] = (V, W, T)


@dataclass(frozen=True)
class ObservationPoint:
    """A point where the results are reported: the mid-span of span ``span``."""

    name: str  #: ``"midspan_<span>"``, e.g. ``"midspan_1"``
    x_m: float  #: position along the girder [m]
    span: int  #: span number, 1 for the leftmost


@dataclass(frozen=True)
class ElementLocation:
    """Where points lie in the mesh, arrays of the points' shape."""

    element: np.ndarray  #: element index (int)
    xi: np.ndarray  #: local coordinate, in [0, 1] on the girder
    length_m: np.ndarray  #: length of that element [m]


class BridgeModel:
    """Finite-element model of a girder over 1 to 3 spans built from a :class:`BridgeConfig`.

    Every span has ``config.n_elements`` equal elements; the supports sit at both ends and over
    every interior pier (``support_x_m``).
    """

    def __init__(self, config: BridgeConfig) -> None:
        self.config = config
        self.spans_m = config.span_lengths_m
        self.length_m = config.total_length_m
        n_per_span = config.n_elements
        self.n_elements = n_per_span * len(self.spans_m)
        #: Positions of the supports [m]: 0, the piers, the total length.
        self.support_x_m = np.concatenate([[0.0], np.cumsum(self.spans_m)])
        self.support_x_m[-1] = self.length_m
        #: (n_elements,) length of every element [m], equal within a span.
        self.element_lengths_m = np.repeat([s / n_per_span for s in self.spans_m], n_per_span)
        pieces = [np.linspace(a, b, n_per_span + 1)[:-1]
                  for a, b in zip(self.support_x_m[:-1], self.support_x_m[1:], strict=True)]
        self.node_x_m = np.concatenate([*pieces, [self.length_m]])
        self.supports = tuple(Support(float(x), k * n_per_span)
                              for k, x in enumerate(self.support_x_m))
        self.observation_points = tuple(
            ObservationPoint(f"midspan_{k + 1}", float(a + 0.5 * s), k + 1)
            for k, (a, s) in enumerate(zip(self.support_x_m[:-1], self.spans_m, strict=True)))
        n_nodes = self.node_x_m.size
        fixed = [sup.node * DOFS_PER_NODE + d for sup in self.supports for d in sup.fixed]
        self.n_dofs_total = n_nodes * DOFS_PER_NODE
        self.free_dofs = np.setdiff1d(np.arange(self.n_dofs_total), fixed)

    # ------------------------------------------------------------------ geometry
    def on_bridge(self, x_m: np.ndarray) -> np.ndarray:
        """Whether points ``x_m`` [m] lie on the girder, ``0 <= x <= length_m`` (bool array)."""
        x = np.asarray(x_m, dtype=float)
        return (x >= 0.0) & (x <= self.length_m)

    def locate(self, x_m: np.ndarray) -> ElementLocation:
        """Element, local coordinate and element length of points ``x_m`` on the girder.

        A point on a node belongs to the element to its right (the last node to the last
        element); points off the girder get the end elements (and an ``xi`` outside [0, 1]).
        """
        x = np.asarray(x_m, dtype=float)
        n_per_span = self.config.n_elements
        span = np.searchsorted(self.support_x_m[1:-1], x, side="right")
        le = self.element_lengths_m[span * n_per_span]
        local = x - self.support_x_m[span]
        within = np.clip(np.floor(local / le).astype(int), 0, n_per_span - 1)
        elem = np.clip(span * n_per_span + within, 0, self.n_elements - 1)
        return ElementLocation(elem, local / le - within, le)

    # ------------------------------------------------------------------ section properties
    @property
    def shear_modulus_pa(self) -> float:
        """G = E / (2 (1 + nu)) [Pa]."""
        c = self.config
        return c.elastic_modulus_pa / (2.0 * (1.0 + c.poisson_ratio))

    @property
    def polar_mass_kg_m(self) -> float:
        """Rotational inertia per length about the girder axis [kg m^2/m].

        Girder: density * (I_vertical + I_lateral); secondary dead load: a uniform strip of the
        deck width, extra_mass * b^2 / 12.
        """
        c = self.config
        return (c.density_kg_m3 * (c.inertia_vertical_m4 + c.inertia_lateral_m4)
                + c.extra_mass_kg_m * c.deck_width_m**2 / 12.0)

    # ------------------------------------------------------------------ matrices
    def _element_matrices(self, le: float) -> tuple[tuple[np.ndarray, ...], ...]:
        """((kb_v, kb_w, kt), (mb, mt)) of one element of length ``le`` [m]."""
        c = self.config
        kb_w = _bending_stiffness(c.elastic_modulus_pa * c.inertia_vertical_m4, le)
        kb_v = _bending_stiffness(c.elastic_modulus_pa * c.inertia_lateral_m4, le)
        mb = _bending_mass(c.mass_per_length_kg_m, le)
        gj = self.shear_modulus_pa * c.torsion_constant_m4
        kt = (gj / le) * np.array([[1.0, -1.0], [-1.0, 1.0]])
        mt = (self.polar_mass_kg_m * le / 6.0) * np.array([[2.0, 1.0], [1.0, 2.0]])
        return (kb_v, kb_w, kt), (mb, mt)

    @cached_property
    def _matrices(self) -> tuple[np.ndarray, np.ndarray]:
        n = self.n_dofs_total
        k_full = np.zeros((n, n))
        m_full = np.zeros((n, n))
        per_span = [self._element_matrices(s / self.config.n_elements) for s in self.spans_m]
        for e in range(self.n_elements):
            (kb_v, kb_w, kt), (mb, mt) = per_span[e // self.config.n_elements]
            a, b = e * DOFS_PER_NODE, (e + 1) * DOFS_PER_NODE
            for (d1, d2), kk in (((V, DV), kb_v), ((W, DW), kb_w)):
                idx = np.array([a + d1, a + d2, b + d1, b + d2])
                k_full[np.ix_(idx, idx)] += kk
                m_full[np.ix_(idx, idx)] += mb
            idx = np.array([a + T, b + T])
            k_full[np.ix_(idx, idx)] += kt
            m_full[np.ix_(idx, idx)] += mt
        f = self.free_dofs
        return m_full[np.ix_(f, f)], k_full[np.ix_(f, f)]

    @property
    def mass(self) -> np.ndarray:
        """Mass matrix on the free DOFs [kg, kg m, kg m^2]."""
        return self._matrices[0]

    @property
    def stiffness(self) -> np.ndarray:
        """Stiffness matrix on the free DOFs."""
        return self._matrices[1]

    # ------------------------------------------------------------------ modes and damping
    @cached_property
    def all_modes(self) -> Modes:
        """Every mode of the FE model, lowest first."""
        eigvals, shapes = scipy.linalg.eigh(self.stiffness, self.mass)
        omegas = np.sqrt(np.clip(eigvals, 0.0, None))
        kinds = self._classify(shapes)
        a0, a1 = self._rayleigh_coefficients(omegas, kinds)
        zeta = a0 / (2 * omegas) + a1 * omegas / 2
        return Modes(omegas / (2 * np.pi), shapes, kinds, zeta)

    def modes(self, n_modes: int | None) -> Modes:
        """The lowest ``n_modes`` modes (all of them for ``None``)."""
        full = self.all_modes
        if n_modes is None or n_modes >= full.frequencies_hz.size:
            return full
        s = slice(0, n_modes)
        return Modes(full.frequencies_hz[s], full.shapes[:, s], full.kinds[s],
                     full.damping_ratios[s])

    def _classify(self, shapes: np.ndarray) -> tuple[ModeKind, ...]:
        kinetic = shapes * (self.mass @ shapes)  # per-DOF share of phi^T M phi
        dof_kind = self.free_dofs % DOFS_PER_NODE
        names: tuple[ModeKind, ...] = ("lateral", "vertical", "torsional")
        groups = ((V, DV), (W, DW), (T,))
        shares = np.array([kinetic[np.isin(dof_kind, g)].sum(axis=0) for g in groups])
        return tuple(names[i] for i in np.argmax(shares, axis=0))

    def _rayleigh_coefficients(
        self, omegas: np.ndarray, kinds: tuple[ModeKind, ...]
    ) -> tuple[float, float]:
        """Rayleigh a0, a1 giving the damping ratio at the first vertical and lateral modes."""
        zeta = self.config.damping_ratio
        w1 = omegas[kinds.index("vertical")]
        w2 = omegas[kinds.index("lateral")]
        return 2 * zeta * w1 * w2 / (w1 + w2), 2 * zeta / (w1 + w2)

    @cached_property
    def rayleigh_coefficients(self) -> tuple[float, float]:
        """(a0 [1/s], a1 [s]) of C = a0 M + a1 K."""
        modes = self.all_modes
        return self._rayleigh_coefficients(modes.omegas, modes.kinds)

    @property
    def damping(self) -> np.ndarray:
        """Rayleigh damping matrix C = a0 M + a1 K on the free DOFs."""
        a0, a1 = self.rayleigh_coefficients
        return a0 * self.mass + a1 * self.stiffness

    # ------------------------------------------------------------------ interpolation
    def element_table(self, shapes: np.ndarray) -> np.ndarray:
        """Element DOF values of DOF-space vectors: ``(n_elements, 10, k)``.

        Rows per element: (v1, v1', v2, v2', w1, w1', w2, w2', theta1, theta2), zero at fixed
        DOFs. Built once per basis; :meth:`fields_at` gathers one row block per point.
        """
        padded = np.zeros((self.n_dofs_total, shapes.shape[1]))
        padded[self.free_dofs] = shapes
        base = np.arange(self.n_elements)[:, None] * DOFS_PER_NODE
        offsets = np.array([V, DV, V + DOFS_PER_NODE, DV + DOFS_PER_NODE,
                            W, DW, W + DOFS_PER_NODE, DW + DOFS_PER_NODE,
                            T, T + DOFS_PER_NODE])
        return padded[base + offsets]

    def fields_at(self, x_m: np.ndarray, shapes: np.ndarray,
                  table: np.ndarray | None = None) -> PointShapes:
        """Values of DOF-space vectors (columns of ``shapes``) at points ``x_m``.

        ``shapes`` is ``(n_free, k)``, e.g. mode shapes or an identity for the full FE model;
        the result arrays are ``x_m.shape + (k,)``. Only the element's own DOFs are gathered,
        so memory stays ``x.size * k``. Points off the bridge give zeros. Pass the
        :meth:`element_table` of ``shapes`` to reuse it across calls.
        """
        x = np.asarray(x_m, dtype=float)
        on = self.on_bridge(x)
        where = self.locate(x)
        elem, le = where.element, where.length_m
        xi = np.where(on, where.xi, 0.0)
        n, _, ddn = hermite(xi, le)
        lin = np.stack([1 - xi, xi], axis=-1)
        scale = on[..., None].astype(float)
        n, ddn, lin = n * scale, ddn * scale, lin * scale
        if table is None:
            table = self.element_table(shapes)

        def combine(weights: np.ndarray, rows: np.ndarray) -> np.ndarray:
            return np.einsum("...j,...jk->...k", weights, rows)

        w_rows = table[elem, 4:8]  # gather only the rows each field needs, (..., 4, k)
        return PointShapes(w=combine(n, w_rows), w_xx=combine(ddn, w_rows),
                           v=combine(n, table[elem, 0:4]), theta=combine(lin, table[elem, 8:10]))

    def point_shapes(self, x_m: np.ndarray) -> PointShapes:
        """Interpolation rows for points ``x_m``: arrays ``x_m.shape + (n_free,)``."""
        return self.fields_at(x_m, np.eye(self.free_dofs.size))

    def slopes_at(self, x_m: np.ndarray, table: np.ndarray
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """x-derivatives (dw/dx, dv/dx, dtheta/dx) [1/m] at points ``x_m`` on the girder.

        ``table`` is the :meth:`element_table` of a basis ``(n_elements, 10, k)``; the arrays
        are ``(x_m.size, k)`` (the torsion slope is the element's constant one).
        """
        where = self.locate(np.asarray(x_m, dtype=float).reshape(-1))
        elem, le = where.element, where.length_m
        _, dn, _ = hermite(where.xi, le)

        def gather(block: slice) -> np.ndarray:
            return np.einsum("ij,ijk->ik", dn, table[elem, block])

        return (gather(slice(4, 8)), gather(slice(0, 4)),
                (table[elem, 9] - table[elem, 8]) / le[:, None])

    def observation_rows(self) -> PointShapes:
        """Rows giving w, v, theta (and w_xx) of the girder axis at every observation point
        from the free DOFs, arrays ``(n_points, n_free)``."""
        return self.point_shapes(np.array([p.x_m for p in self.observation_points]))

    def midspan_rows(self, span: int = 1) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Rows giving (w, v, theta) of the girder axis at the mid-span of ``span`` (1 for the
        leftmost) from the free DOFs."""
        s = self.point_shapes(np.array([self.observation_points[span - 1].x_m]))
        return s.w[0], s.v[0], s.theta[0]

    def static_deflection(self, force: np.ndarray) -> np.ndarray:
        """Static displacements K^-1 f on the free DOFs."""
        return np.linalg.solve(self.stiffness, force)
