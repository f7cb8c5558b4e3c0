"""Newmark integration of constant-matrix systems as exact IIR filters (see the package doc)."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
import scipy.linalg
import scipy.signal

from simcore.newmark.checks import check_parameters, finite, initial
from simcore.newmark.stepper import NewmarkStepper

logger = logging.getLogger(__name__)

#: Eigenvector condition number above which :func:`newmark_lti` uses the step loop.
MAX_EIGENVECTOR_CONDITION = 1.0e8


@dataclass(frozen=True)
class NewmarkResult:
    """Time histories of a Newmark integration.

    Arrays have shape ``(n_steps, n_dof)`` (or ``(n_steps, n_dof, n_batch)`` for a batched
    force); row ``n`` is time ``n * dt``.
    """

    displacement: np.ndarray  #: u [m or rad, or modal coordinate]
    velocity: np.ndarray  #: v = du/dt
    acceleration: np.ndarray  #: a = d2u/dt2
    dt: float  #: time step [s]
    beta: float
    gamma: float
    #: ``"modal-iir"``, ``"eigen-iir"`` or ``"step-loop"``.
    method: str
    #: Condition number of the amplification eigenvectors (eigen path), else ``None``.
    condition_number: float | None = None

    @property
    def n_steps(self) -> int:
        """Number of time points (including t = 0)."""
        return int(self.displacement.shape[0])

    def describe(self) -> dict[str, object]:
        """What the integrator did, for logs and result metadata."""
        return {"method": self.method, "n_steps": self.n_steps, "dt_s": self.dt,
                "beta": self.beta, "gamma": self.gamma,
                "condition_number": self.condition_number}



def _modal_amplification(
    omegas: np.ndarray, zetas: np.ndarray, dt: float, beta: float, gamma: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplification ``A`` (n, 2, 2) and load vectors ``L1, L0`` (n, 2) of unit-mass oscillators."""
    k = omegas**2
    c = 2.0 * zetas * omegas
    s = 1.0 + gamma * dt * c + beta * dt**2 * k
    # a_n = f_n - c v_n - k u_n ; predictor p = (u + dt v + dt^2 (1/2-b) a, v + dt (1-g) a)
    hb, hg = dt**2 * (0.5 - beta), dt * (1.0 - gamma)
    pu_u, pu_v, pu_f = 1.0 - hb * k, dt - hb * c, hb
    pv_u, pv_v, pv_f = -hg * k, 1.0 - hg * c, hg
    # a_{n+1} = (f_{n+1} - c pv - k pu) / s
    an_u = -(c * pv_u + k * pu_u) / s
    an_v = -(c * pv_v + k * pu_v) / s
    an_f0 = -(c * pv_f + k * pu_f) / s
    an_f1 = 1.0 / s
    bd2, gd = beta * dt**2, gamma * dt
    a_mat = np.empty(omegas.shape + (2, 2))
    a_mat[..., 0, 0] = pu_u + bd2 * an_u
    a_mat[..., 0, 1] = pu_v + bd2 * an_v
    a_mat[..., 1, 0] = pv_u + gd * an_u
    a_mat[..., 1, 1] = pv_v + gd * an_v
    l1 = np.stack([bd2 * an_f1, gd * an_f1], axis=-1)
    l0 = np.stack([pu_f + bd2 * an_f0, pv_f + gd * an_f0], axis=-1)
    return a_mat, l1, l0


def newmark_modal(
    omegas: np.ndarray,
    zetas: np.ndarray,
    modal_force: np.ndarray,
    dt: float,
    *,
    q0: np.ndarray | None = None,
    qd0: np.ndarray | None = None,
    beta: float = 0.25,
    gamma: float = 0.5,
) -> NewmarkResult:
    r"""Integrate decoupled unit-mass modal oscillators.

    .. math::

        \ddot q_k + 2 \zeta_k \omega_k \dot q_k + \omega_k^2 q_k = p_k(t)

    Each mode's Newmark recurrence is the exact second-order IIR filter

    .. math::

        X(z) = (z I - A)^{-1} (z L_1 + L_0) P(z) + (z I - A)^{-1} z\, (x_0 - L_1 p_0)

    run by :func:`scipy.signal.lfilter` (the second term is the free response from the initial
    state). Accelerations follow from the equation of motion at every step.

    Parameters
    ----------
    omegas : (n_modes,) array
        Circular frequencies :math:`\omega_k` [rad/s], >= 0.
    zetas : (n_modes,) array
        Damping ratios :math:`\zeta_k` [-], >= 0.
    modal_force : (n_steps, n_modes) or (n_steps, n_modes, n_batch) array
        Modal force per unit modal mass :math:`p_k(t_n)` [1/s^2 times the modal unit].
    dt : float
        Time step [s].
    q0, qd0 : array, optional
        Initial modal displacement and velocity, broadcastable to ``modal_force[0]``.
    beta, gamma : float
        Newmark parameters.

    Returns
    -------
    NewmarkResult
        ``q, qd, qdd`` histories with the shape of ``modal_force``; ``method="modal-iir"``.
    """
    check_parameters(dt, beta, gamma)
    w = finite("omegas", omegas).ravel()
    z = finite("zetas", zetas).ravel()
    p = finite("modal_force", modal_force)
    if w.shape != z.shape:
        raise ValueError(f"omegas {w.shape} and zetas {z.shape} differ in shape")
    if np.any(w < 0) or np.any(z < 0):
        raise ValueError("omegas and zetas must be >= 0")
    if p.ndim not in (2, 3) or p.shape[1] != w.size or p.shape[0] < 1:
        raise ValueError(
            f"modal_force has shape {p.shape}, expected (n_steps, {w.size}[, n_batch])")
    u0 = initial("q0", q0, p.shape[1:])
    v0 = initial("qd0", qd0, p.shape[1:])
    a_mat, l1, l0 = _modal_amplification(w, z, dt, beta, gamma)
    u = np.empty_like(p)
    v = np.empty_like(p)
    impulse = np.zeros(p.shape[0])
    impulse[0] = 1.0
    for k in range(w.size):
        a = a_mat[k]
        den = np.array([1.0, -(a[0, 0] + a[1, 1]), a[0, 0] * a[1, 1] - a[0, 1] * a[1, 0]])
        lk1, lk0 = l1[k], l0[k]
        num_u = np.array([lk1[0], lk0[0] - a[1, 1] * lk1[0] + a[0, 1] * lk1[1],
                          -a[1, 1] * lk0[0] + a[0, 1] * lk0[1]])
        num_v = np.array([lk1[1], a[1, 0] * lk1[0] + lk0[1] - a[0, 0] * lk1[1],
                          a[1, 0] * lk0[0] - a[0, 0] * lk0[1]])
        pk = p[:, k]
        u[:, k] = scipy.signal.lfilter(num_u, den, pk, axis=0)
        v[:, k] = scipy.signal.lfilter(num_v, den, pk, axis=0)
        e0u = u0[k] - lk1[0] * pk[0]
        e0v = v0[k] - lk1[1] * pk[0]
        if np.any(e0u != 0.0) or np.any(e0v != 0.0):  # else no free response (at rest)
            free_u = scipy.signal.lfilter([1.0, -a[1, 1]], den, impulse)
            free_uv = scipy.signal.lfilter([0.0, a[0, 1]], den, impulse)
            free_vu = scipy.signal.lfilter([0.0, a[1, 0]], den, impulse)
            free_v = scipy.signal.lfilter([1.0, -a[0, 0]], den, impulse)
            shape = (-1,) + (1,) * (p.ndim - 2)
            u[:, k] += free_u.reshape(shape) * e0u + free_uv.reshape(shape) * e0v
            v[:, k] += free_vu.reshape(shape) * e0u + free_v.reshape(shape) * e0v
    wb = w.reshape((1, -1) + (1,) * (p.ndim - 2))
    zb = z.reshape(wb.shape)
    acc = p - 2.0 * zb * wb * v - wb**2 * u
    logger.debug("newmark_modal: %d modes, %d steps, dt=%g", w.size, p.shape[0], dt)
    return NewmarkResult(u, v, acc, dt, beta, gamma, "modal-iir")


def _lti_operators(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, dt: float, beta: float,
    gamma: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplification ``A`` (2n, 2n) and load matrices ``L1, L0`` (2n, n) of the (u, v) state."""
    n = mass.shape[0]
    eye = np.eye(n)
    minv = np.linalg.solve(mass, eye)
    a_u, a_v, a_f = -minv @ stiffness, -minv @ damping, minv
    hb, hg = dt**2 * (0.5 - beta), dt * (1.0 - gamma)
    pu = [eye + hb * a_u, dt * eye + hb * a_v, hb * a_f]
    pv = [hg * a_u, eye + hg * a_v, hg * a_f]
    s = mass + gamma * dt * damping + beta * dt**2 * stiffness
    s_lu = scipy.linalg.lu_factor(s)
    an = [scipy.linalg.lu_solve(s_lu, -(damping @ b + stiffness @ c)) for b, c in zip(pv, pu,
                                                                                     strict=True)]
    an_f1 = scipy.linalg.lu_solve(s_lu, eye)
    bd2, gd = beta * dt**2, gamma * dt
    a_mat = np.block([[pu[0] + bd2 * an[0], pu[1] + bd2 * an[1]],
                      [pv[0] + gd * an[0], pv[1] + gd * an[1]]])
    l1 = np.vstack([bd2 * an_f1, gd * an_f1])
    l0 = np.vstack([pu[2] + bd2 * an[2], pv[2] + gd * an[2]])
    return a_mat, l1, l0


def _check_system(
    mass: np.ndarray, damping: np.ndarray, stiffness: np.ndarray, force: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    m = finite("mass", mass)
    c = finite("damping", damping)
    k = finite("stiffness", stiffness)
    f = finite("force", force)
    n = m.shape[0] if m.ndim == 2 else -1
    for name, mat in (("mass", m), ("damping", c), ("stiffness", k)):
        if mat.shape != (n, n):
            raise ValueError(f"{name} has shape {mat.shape}, expected square ({n}, {n})")
    if f.ndim not in (2, 3) or f.shape[1] != n or f.shape[0] < 1:
        raise ValueError(f"force has shape {f.shape}, expected (n_steps, {n}[, n_batch])")
    return m, c, k, f


def newmark_lti(
    mass: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    force: np.ndarray,
    dt: float,
    *,
    u0: np.ndarray | None = None,
    v0: np.ndarray | None = None,
    beta: float = 0.25,
    gamma: float = 0.5,
    method: str = "auto",
) -> NewmarkResult:
    r"""Integrate a constant-matrix system :math:`M a + C v + K u = f(t)`.

    The amplification matrix is diagonalised once, :math:`A = V \Lambda V^{-1}`; the
    eigen-components :math:`y = V^{-1} x` obey :math:`y_{n+1} = \lambda y_n + g_{n+1}` with
    :math:`g_{n+1} = V^{-1}(L_1 f_{n+1} + L_0 f_n)`, each one first-order IIR filter. When
    :math:`\kappa(V) >` :data:`MAX_EIGENVECTOR_CONDITION` (near-defective :math:`A`, e.g.
    critically damped pairs) the plain step loop is used instead.

    Parameters
    ----------
    mass, damping, stiffness : (n, n) arrays
        Constant system matrices; ``mass`` must be invertible.
    force : (n_steps, n) or (n_steps, n, n_batch) array
        Load history at ``t_n = n * dt`` [N].
    dt : float
        Time step [s].
    u0, v0 : array, optional
        Initial displacement and velocity, broadcastable to ``force[0]``.
    beta, gamma : float
        Newmark parameters.
    method : {"auto", "eigen", "loop"}
        ``"auto"`` takes the eigen path unless it is ill-conditioned.

    Returns
    -------
    NewmarkResult
        ``method`` says which path ran; ``condition_number`` is :math:`\kappa(V)` if computed.
    """
    check_parameters(dt, beta, gamma)
    if method not in ("auto", "eigen", "loop"):
        raise ValueError(f"method must be 'auto', 'eigen' or 'loop', got {method!r}")
    m, c, k, f = _check_system(mass, damping, stiffness, force)
    n = m.shape[0]
    x0u = initial("u0", u0, f.shape[1:])
    x0v = initial("v0", v0, f.shape[1:])
    cond: float | None = None
    if method != "loop":
        eigen = _eigen_system(m.tobytes(), c.tobytes(), k.tobytes(), n, float(dt),
                              float(beta), float(gamma))
        cond = eigen.condition_number
        if cond <= MAX_EIGENVECTOR_CONDITION or method == "eigen":
            by_dof = _by_dof(f)
            n_batch = by_dof.shape[1] // f.shape[0]
            x0 = np.concatenate([x0u, x0v], axis=0).reshape(2 * n, n_batch)
            x = _eigen_filter(eigen, by_dof, x0, n_batch)
            acc = _accelerations(m, c, k, by_dof, x[:n], x[n:])
            logger.debug("newmark_lti: eigen path, %d dofs, cond=%.3g", n, cond)
            return NewmarkResult(_by_step(x[:n], f.shape), _by_step(x[n:], f.shape),
                                 _by_step(acc, f.shape), dt, beta, gamma, "eigen-iir", cond)
        logger.warning("newmark_lti: eigenvector condition %.3g > %.3g, using the step loop",
                       cond, MAX_EIGENVECTOR_CONDITION)
    stepper = NewmarkStepper(dt, beta=beta, gamma=gamma)
    u, v, acc = stepper.run_lti(m, c, k, f, x0u, x0v)
    return NewmarkResult(u, v, acc, dt, beta, gamma, "step-loop", cond)


def apply_matrix(matrix: np.ndarray, history: np.ndarray) -> np.ndarray:
    """``matrix @ history[t]`` for every t; ``history`` is (n_steps, n[, n_batch]).

    One BLAS product over all steps (a stacked ``matmul`` of small matrices runs a loop per
    step); a batched result is a ``(n_steps, m, n_batch)`` view of a ``(m, n_steps, n_batch)``
    array, so ``out[:, j]`` is contiguous.
    """
    if history.ndim == 2:
        return history @ matrix.T
    return np.moveaxis(np.tensordot(matrix, history, axes=([1], [1])), 0, 1)


def _by_dof(history: np.ndarray) -> np.ndarray:
    """(n_steps, n[, n_batch]) -> contiguous (n, n_steps * n_batch), step-major columns."""
    steps = history.reshape(history.shape[:2] + (-1,))
    return np.ascontiguousarray(np.moveaxis(steps, 1, 0)).reshape(history.shape[1], -1)


def _by_step(by_dof: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Inverse of :func:`_by_dof`: a ``shape`` view of a (n, n_steps * n_batch) array."""
    n = by_dof.shape[0]
    return np.moveaxis(by_dof.reshape((n, shape[0], -1)), 0, 1).reshape(shape)


@dataclass(frozen=True)
class _EigenSystem:
    """The diagonalised recurrence of :func:`newmark_lti`, reduced to one component of each
    complex-conjugate pair (see :func:`_eigen_filter`)."""

    lam: np.ndarray  #: (k,) kept eigenvalues of A
    vinv: np.ndarray  #: (k, 2n) their rows of V^-1 (initial state -> components)
    b1: tuple[np.ndarray, np.ndarray]  #: real, imaginary part of V^-1 L1, kept rows
    b0: tuple[np.ndarray, np.ndarray]  #: real, imaginary part of V^-1 L0, kept rows
    w: tuple[np.ndarray, np.ndarray]  #: real, imaginary part of V, kept columns, pairs x 2
    condition_number: float  #: kappa(V)


@lru_cache(maxsize=16)
def _eigen_system(mass: bytes, damping: bytes, stiffness: bytes, n: int, dt: float,
                  beta: float, gamma: float) -> _EigenSystem:
    """Eigen-decomposition of the Newmark recurrence of ``(M, C, K)`` (given as the bytes of
    (n, n) float arrays, so that it is cached: a staggered iteration integrates the same
    system again and again).

    ``A`` is real, so its complex eigenpairs are conjugate and so are their components: each
    pair keeps the one with positive imaginary part, counted twice in the real part of
    :math:`x = V y`.
    """
    m, c, k = (np.frombuffer(b, dtype=float).reshape(n, n) for b in (mass, damping, stiffness))
    a_mat, l1, l0 = _lti_operators(m, c, k, dt, beta, gamma)
    lam, vec = np.linalg.eig(a_mat)
    cond = float(np.linalg.cond(vec))
    vinv = np.linalg.inv(vec)
    if np.count_nonzero(lam.imag > 0.0) == np.count_nonzero(lam.imag < 0.0):
        keep = lam.imag >= 0.0
        weight = np.where(lam.imag > 0.0, 2.0, 1.0)[keep]
    else:  # unpaired (cannot happen for a real A): keep every component
        keep = np.ones(lam.shape, dtype=bool)
        weight = np.ones(lam.shape)
    vinv = vinv[keep]
    b1, b0, w = vinv @ l1, vinv @ l0, vec[:, keep] * weight

    def parts(z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return np.ascontiguousarray(z.real), np.ascontiguousarray(z.imag)

    return _EigenSystem(lam[keep], vinv, parts(b1), parts(b0), parts(w), cond)


def _eigen_filter(eigen: _EigenSystem, force: np.ndarray, x0: np.ndarray, n_batch: int
                  ) -> np.ndarray:
    """Run the kept eigen-components of the (u, v) recurrence as first-order IIR filters.

    ``force`` is :func:`_by_dof` of the load, ``x0`` the initial state ``(2n, n_batch)``;
    returns the state ``(2n, n_steps * n_batch)``. Products with the complex matrices are
    split into real BLAS products; a component of a real eigenvalue runs as a real filter
    (its column of V is real, so its imaginary part never reaches the state).
    """
    now, before = force[:, n_batch:], force[:, :-n_batch]
    g_re = eigen.b1[0] @ now + eigen.b0[0] @ before
    g_im = eigen.b1[1] @ now + eigen.b0[1] @ before
    lam = eigen.lam
    y0 = eigen.vinv @ x0
    n_steps = force.shape[1] // n_batch
    y_re = np.empty((lam.size, n_steps, n_batch))
    y_im = np.empty_like(y_re)
    g = np.empty(g_re.shape[1:], dtype=complex)
    for j in range(lam.size):
        if lam[j].imag == 0.0:  # a real component: real input and state, a real filter
            out, _ = scipy.signal.lfilter([1.0], [1.0, -lam[j].real],
                                          g_re[j].reshape(-1, n_batch), axis=0,
                                          zi=(lam[j].real * y0[j].real)[None, :])
            y_re[j, 0], y_re[j, 1:], y_im[j] = y0[j].real, out, 0.0
            continue
        g.real, g.imag = g_re[j], g_im[j]
        out, _ = scipy.signal.lfilter([1.0], [1.0, -lam[j]], g.reshape(-1, n_batch), axis=0,
                                      zi=(lam[j] * y0[j])[None, :])
        y_re[j, 0], y_im[j, 0] = y0[j].real, y0[j].imag
        y_re[j, 1:], y_im[j, 1:] = out.real, out.imag
    return (eigen.w[0] @ y_re.reshape(lam.size, -1)
            - eigen.w[1] @ y_im.reshape(lam.size, -1))


def _accelerations(m: np.ndarray, c: np.ndarray, k: np.ndarray, force: np.ndarray,
                   u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """a = M^-1 (f - C v - K u) at every step, from the equation of motion (arrays as
    :func:`_by_dof`)."""
    m_inv = scipy.linalg.cho_solve(scipy.linalg.cho_factor(m), np.eye(m.shape[0]))
    return m_inv @ (force - c @ v - k @ u)
