"""Nonlinear disturbance observer of the load torque (paper Sec. 3.3, after Chen et al. 2000).

Model (Eq. 1–2) with the observer's own, nominal ``M, C, G`` (an :class:`~hydroarm.arm.Arm`
without payload, or any object with the same methods):

    M(q) q̈ + C(q, q̇) q̇ + G(q) = τ + d

**Sign convention.** ``d`` is the torque the world applies to the arm *in addition* to the
actuators (the paper's ``τ_load``), so ``d̂ ≈ d``. A payload of ``m`` [kg] at the end effector,
absent from the model, gives at rest ``d = G_model(q) − G_true(q) = J_ee(q)ᵀ (0, 0, −m g)``: the
generalised force of the payload's weight (``J_ee`` the linear end-effector Jacobian in the base
frame, z up). For the shipped arm tilted toward +x (q2, q3 > 0) both d̂2 and d̂3 are positive:
the weight pulls the arm further down.

**Observer** (``X = [[1,0,0],[1,1,0],[1,1,1]]``, α > 0 [kg·m²/s])::

    d̂ = z + p(q̇),   p(q̇) = α X q̇,   L(q) = ∂p/∂q̇ · M(q)⁻¹ = α X M(q)⁻¹
    ż = −L z + L (C q̇ + G − τ − p)

Then ``d/dt d̂ = ż + α X q̈ = L (d − d̂)``, using ``α X q̈ = L M q̈ = L (τ + d − C q̇ − G)``: no
acceleration is measured. For a constant ``d`` and a frozen configuration the error
``e = d − d̂`` obeys ``ė = −α X M⁻¹ e``, so ``e(t) = exp(−α X M⁻¹ t) e(0)``: the rates are the
eigenvalues of ``α X M⁻¹`` (real parts positive: ``M^(-1/2) X M^(-1/2)`` has the positive definite
symmetric part ``M^(-1/2) (X + Xᵀ)/2 M^(-1/2)``), first order in α and coupled through X.

*Erratum.* The seed prints ``p = α X q̈``; with it ``d/dt d̂`` picks up ``α X q⃛`` and the identity
above fails, and the observer would need the acceleration it exists to avoid. ``variant =
"corrected"`` (default) uses ``q̇``; ``variant = "printed"`` is kept for comparison and uses the
acceleration given to :meth:`update` (or a backward difference of q̇). See docs/paper-notes.md.

**Discretisation** at the controller period ``dt``: q, q̇, τ are samples and τ is held over a
period. Eliminating ``z = d̂ − α X q̇`` (exact algebra, using ``L M = α X``), an update of z is an
update of d̂ driven by the *momentum balance* of the period,

    d̃_k = M (q̇_k − q̇_{k−1}) / dt + n − τ_k,     n = C q̇ + G,

which needs no acceleration: ``Δq̇ / dt`` is the period's mean acceleration exactly, and the
difference of q̇ is what the z-form integrates too (same noise gain, ``α X Δq̇``). Then

- ``method = "exact"`` (default): ``d̂_k = d̃_k + exp(−L̄ dt) (d̂_{k−1} − d̃_k)`` with ``M, n, L``
  the means of the two samples (M̄, n̄, L̄ = α X M̄⁻¹): the exact solution of
  ``d/dt d̂ = L (d − d̂)`` for ``L`` and ``d`` constant over the period, with ``d̃`` the period's
  mean load to second order in dt. Matrix exponential by scaling and squaring with a (6, 6)
  Padé approximant (error below 1e-15). Stable for any α dt (the eigenvalues of L have positive
  real parts); for an arm at rest it reproduces ``exp(−L t)`` exactly.
- ``method = "implicit"``: backward Euler on the z equation, ``z_k = (I + L_k dt)⁻¹ (z_{k−1} +
  L_k dt w_k)``, equivalently ``d̂_k = (I + L_k dt)⁻¹ (d̂_{k−1} + L_k dt d̃_k)`` with the values at
  sample k. Unconditionally stable, first order: each rate λ becomes ``ln(1 + λ dt)/dt``.

(Integrating the z equation exactly with ``w = n − τ − p`` frozen at the sample would lag by a
first-order bias ``≈ ½ α X q̈ dt`` on a moving arm; the momentum form above avoids it.)

References
----------
W.-H. Chen, D. J. Ballance, P. J. Gawthrop, J. O'Reilly, "A nonlinear disturbance observer for
robotic manipulators", IEEE Trans. Ind. Electron. 47(4), 932–938 (2000).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from hydroarm.errors import MeasurementError, ParameterError

__all__ = ["X", "DisturbanceObserver", "expm3"]

X = np.array([[1.0, 0.0, 0.0], [1.0, 1.0, 0.0], [1.0, 1.0, 1.0]])
"""The coupling matrix of p(q̇) = α X q̇ (Sec. 3.3)."""
X.setflags(write=False)

_METHODS = ("exact", "implicit")
_VARIANTS = ("corrected", "printed")



@njit(cache=True, inline="always")
def _mm3(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """A B of 3×3 matrices, unrolled (numba's ``@`` calls BLAS, whose overhead is most of the cost
    at this size)."""
    out = np.empty((3, 3))
    for i in range(3):
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        for j in range(3):
            out[i, j] = a0 * B[0, j] + a1 * B[1, j] + a2 * B[2, j]
    return out


@njit(cache=True, inline="always")
def _mv3(A: np.ndarray, x: np.ndarray) -> np.ndarray:
    """A x of a 3×3 matrix and a 3-vector, unrolled."""
    out = np.empty(3)
    for i in range(3):
        out[i] = A[i, 0] * x[0] + A[i, 1] * x[1] + A[i, 2] * x[2]
    return out


@njit(cache=True)
def _inv3(A: np.ndarray) -> np.ndarray:
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co0 = e * i - f * h
    co1 = f * g - d * i
    co2 = d * h - e * g
    det = a * co0 + b * co1 + c * co2
    out = np.empty((3, 3))
    out[0, 0] = co0 / det
    out[1, 0] = co1 / det
    out[2, 0] = co2 / det
    out[0, 1] = (c * h - b * i) / det
    out[1, 1] = (a * i - c * g) / det
    out[2, 1] = (b * g - a * h) / det
    out[0, 2] = (b * f - c * e) / det
    out[1, 2] = (c * d - a * f) / det
    out[2, 2] = (a * e - b * d) / det
    return out


@njit(cache=True, inline="always")
def _mm3_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:
    """out ← A B of 3×3 matrices (out distinct from A and B)."""
    for i in range(3):
        a0, a1, a2 = A[i, 0], A[i, 1], A[i, 2]
        for j in range(3):
            out[i, j] = a0 * B[0, j] + a1 * B[1, j] + a2 * B[2, j]


@njit(cache=True)
def _expm3(A: np.ndarray) -> np.ndarray:
    """exp(A) of a 3×3 matrix: scale to ‖A‖₁ ≤ 1/2, (6, 6) Padé, square back. Entry by entry on
    one scratch array (the same operations in the same order as the matrix expressions in the
    comments, without their temporaries)."""
    norm = 0.0
    for j in range(3):
        s = abs(A[0, j]) + abs(A[1, j]) + abs(A[2, j])
        if s > norm:
            norm = s
    squarings = 0
    if norm > 0.5:
        squarings = int(math.ceil(math.log2(norm / 0.5)))
    # (6, 6) Padé coefficients c_k = (12 − k)! 6! / (12! k! (6 − k)!)
    c0, c1, c2, c3, c4, c5, c6 = 1.0, 1.0 / 2.0, 5.0 / 44.0, 1.0 / 66.0, 1.0 / 792.0, 1.0 / 15840.0, 1.0 / 665280.0
    w = np.empty((7, 3, 3))
    B, B2, B4, B6, even, P, E = w[0], w[1], w[2], w[3], w[4], w[5], w[6]
    scale = 0.5 ** squarings
    for i in range(3):
        for j in range(3):
            B[i, j] = A[i, j] * scale  # B = A 2^-s
    _mm3_into(B, B, B2)
    _mm3_into(B2, B2, B4)
    _mm3_into(B4, B2, B6)
    for i in range(3):
        for j in range(3):
            e = 1.0 if i == j else 0.0
            even[i, j] = c0 * e + c2 * B2[i, j] + c4 * B4[i, j] + c6 * B6[i, j]  # c0 I + c2 B² + c4 B⁴ + c6 B⁶
            P[i, j] = c1 * e + c3 * B2[i, j] + c5 * B4[i, j]  # c1 I + c3 B² + c5 B⁴
    _mm3_into(B, P, B2)  # odd = B (c1 I + c3 B² + c5 B⁴), in B2
    for i in range(3):
        for j in range(3):
            o = B2[i, j]
            B4[i, j] = even[i, j] - o  # even − odd
            B6[i, j] = even[i, j] + o  # even + odd
    _mm3_into(_inv3(B4), B6, E)
    for _ in range(squarings):
        _mm3_into(E, E, P)
        for i in range(3):
            for j in range(3):
                E[i, j] = P[i, j]
    return E


def expm3(A) -> np.ndarray:
    """Matrix exponential of a 3×3 matrix (the observer's kernel; tested against scipy)."""
    A = np.ascontiguousarray(A, dtype=np.float64)
    if A.shape != (3, 3):
        raise ParameterError(f"expm3 needs a (3, 3) matrix, got shape {A.shape}")
    return _expm3(A).copy()


@njit(cache=True)
def _gain(M: np.ndarray, alpha: float) -> np.ndarray:
    """L = α X M⁻¹: X is lower-triangular ones, so the rows of X M⁻¹ are cumulative sums."""
    Minv = _inv3(M)
    L = np.empty((3, 3))
    for j in range(3):
        L[0, j] = alpha * Minv[0, j]
        L[1, j] = L[0, j] + alpha * Minv[1, j]
        L[2, j] = L[1, j] + alpha * Minv[2, j]
    return L


@njit(cache=True, inline="always")
def _relax(x, target, L, dt, exact):
    """x after one period dt of ẋ = −L (x − target) with the target held: exactly (matrix
    exponential, ``exact``) or by implicit Euler, (I + dt L) x⁺ = x + dt L target."""
    if exact:
        return target + _mv3(_expm3(-dt * L), x - target)
    return _mv3(_inv3(np.eye(3) + dt * L), x + dt * _mv3(L, target))


@njit(cache=True)
def _step_corrected(M0: np.ndarray, M1: np.ndarray, n0: np.ndarray, n1: np.ndarray, tau: np.ndarray,
                    qd0: np.ndarray, qd1: np.ndarray, d_hat: np.ndarray, alpha: float, dt: float,
                    exact: bool) -> None:
    """One period of the corrected observer, in place on d_hat (module docstring). Entry by entry
    on one scratch array, in the order of the matrix expressions in the comments."""
    w = np.empty((8, 3))
    M, n, d_raw, A = w[0:3], w[3], w[4], w[5:8]
    for i in range(3):
        for j in range(3):
            M[i, j] = 0.5 * (M0[i, j] + M1[i, j]) if exact else M1[i, j]  # M̄ or M_k
        n[i] = 0.5 * (n0[i] + n1[i]) if exact else n1[i]
    L = _gain(M, alpha)
    v0, v1, v2 = (qd1[0] - qd0[0]) / dt, (qd1[1] - qd0[1]) / dt, (qd1[2] - qd0[2]) / dt
    for i in range(3):
        d_raw[i] = M[i, 0] * v0 + M[i, 1] * v1 + M[i, 2] * v2 + n[i] - tau[i]  # M Δq̇ / dt + n − τ
    if not exact:
        new = _relax(d_hat, d_raw, L, dt, exact)
        for i in range(3):
            d_hat[i] = new[i]
        return
    ndt = -dt
    for i in range(3):
        for j in range(3):
            A[i, j] = ndt * L[i, j]
    E = _expm3(A)
    r0, r1, r2 = d_hat[0] - d_raw[0], d_hat[1] - d_raw[1], d_hat[2] - d_raw[2]
    for i in range(3):
        d_hat[i] = d_raw[i] + (E[i, 0] * r0 + E[i, 1] * r1 + E[i, 2] * r2)  # d̃ + exp(−L̄ dt) (d̂ − d̃)


@njit(cache=True)
def _step_printed(M: np.ndarray, n: np.ndarray, tau: np.ndarray, qdd: np.ndarray, z: np.ndarray,
                  d_hat: np.ndarray, alpha: float, dt: float, exact: bool) -> None:
    """One period of the printed observer (p = α X q̈), z-form, in place on z and d_hat."""
    L = _gain(M, alpha)
    p = np.empty(3)
    p[0] = alpha * qdd[0]
    p[1] = p[0] + alpha * qdd[1]
    p[2] = p[1] + alpha * qdd[2]
    w = n - tau - p
    new = _relax(z, w, L, dt, exact)
    for i in range(3):
        z[i] = new[i]
        d_hat[i] = new[i] + p[i]


class DisturbanceObserver:
    """Observer of the load torque ``d`` in ``M q̈ + C q̇ + G = τ + d`` (module docstring).

    Parameters
    ----------
    arm_model
        The observer's model: an object with ``mass_matrix(q)`` and either
        ``nonlinear_effects(q, v)`` or ``coriolis_matrix(q, v)`` and ``gravity(q)``
        (:class:`hydroarm.arm.Arm`, :class:`hydroarm.analytic.PaperModel`). Give it the nominal
        arm, not the plant, so that an unknown payload is really unknown.
    alpha
        Observer gain α [kg·m²/s], > 0. The error rates are the eigenvalues of α X M(q)⁻¹.
    dt
        Update period [s], > 0.
    method
        ``"exact"`` (default) or ``"implicit"``: the discretisation of the z equation.
    variant
        ``"corrected"`` (default, p = α X q̇) or ``"printed"`` (p = α X q̈, as in the seed).
    """

    def __init__(self, arm_model, alpha: float, dt: float, *, method: str = "exact",
                 variant: str = "corrected") -> None:
        alpha = float(alpha)
        dt = float(dt)
        if not (math.isfinite(alpha) and alpha > 0.0):
            raise ParameterError(f"observer gain alpha must be finite and > 0 [kg*m^2/s], got {alpha!r}")
        if not (math.isfinite(dt) and dt > 0.0):
            raise ParameterError(f"observer period dt must be finite and > 0 [s], got {dt!r}")
        if method not in _METHODS:
            raise ParameterError(f"observer method must be one of {_METHODS}, got {method!r}")
        if variant not in _VARIANTS:
            raise ParameterError(f"observer variant must be one of {_VARIANTS}, got {variant!r}")
        if not callable(getattr(arm_model, "mass_matrix", None)):
            raise ParameterError(f"arm_model needs a mass_matrix(q) method, got {type(arm_model).__name__}")
        if callable(getattr(arm_model, "nonlinear_effects", None)):
            self._nle = arm_model.nonlinear_effects
        elif callable(getattr(arm_model, "coriolis_matrix", None)) and callable(getattr(arm_model, "gravity", None)):
            self._nle = lambda q, v: arm_model.coriolis_matrix(q, v) @ v + arm_model.gravity(q)
        else:
            raise ParameterError("arm_model needs nonlinear_effects(q, v), or coriolis_matrix(q, v) and gravity(q)")
        self.arm_model = arm_model
        self.alpha = alpha
        self.dt = dt
        self.method = method
        self.variant = variant
        self._exact = method == "exact"
        self._aX = alpha * X
        self._z = np.zeros(3)
        self._d_hat = np.zeros(3)
        self._qd_prev = np.zeros(3)
        self._M_prev: np.ndarray | None = None
        self._n_prev = np.zeros(3)

    def gain(self, q) -> np.ndarray:
        """L(q) = α X M(q)⁻¹ [1/s]."""
        return self._aX @ np.linalg.inv(self.arm_model.mass_matrix(np.asarray(q, np.float64)))

    @property
    def d_hat(self) -> np.ndarray:
        """The latest estimate d̂ [N·m] (a copy)."""
        return self._d_hat.copy()

    def reset(self, q, qd, d_hat=None) -> None:
        """Start from the state (q [rad], q̇ [rad/s]) with estimate ``d_hat`` [N·m] (default 0)."""
        q = self._vector("q", q)
        qd = self._vector("qd", qd)
        d0 = np.zeros(3) if d_hat is None else self._vector("d_hat", d_hat)
        self._d_hat = d0.copy()
        self._z = d0.copy()  # printed variant: p(q̈ = 0) = 0 at rest
        self._qd_prev = qd
        self._M_prev = np.array(self.arm_model.mass_matrix(q), np.float64)
        self._n_prev = np.array(self._nle(q, qd), np.float64)

    def set_state(self, d_hat, qd_prev, M_prev, n_prev) -> None:
        """Take over the state a compiled controller advanced (corrected variant): the estimate
        d̂ [N·m], and q̇ [rad/s], M and C q̇ + G [N·m] of the last sample. Copies are kept."""
        self._d_hat = np.array(d_hat, np.float64)
        self._z = self._d_hat.copy()
        self._qd_prev = np.array(qd_prev, np.float64)
        self._M_prev = np.array(M_prev, np.float64)
        self._n_prev = np.array(n_prev, np.float64)

    def update(self, q, qd, tau, qdd=None, *, M=None, n=None) -> np.ndarray:
        """Advance one period to the sample (q, q̇, τ) and return d̂ [N·m], shape (3,).

        ``tau`` [N·m] is the joint torque the actuators applied over the period that ends at this
        sample. ``qdd`` [rad/s²] is used only by ``variant="printed"`` (default: backward
        difference of q̇). ``M`` (3, 3) and ``n`` (3,) may pass the model's ``M(q)`` and
        ``C(q, q̇) q̇ + G(q)`` at this sample when the caller has them already (a controller
        does), saving their evaluation; they must come from the same model. Call :meth:`reset`
        first. Raises
        :class:`~hydroarm.errors.MeasurementError` if the result is not finite (a NaN or inf
        among the inputs); the state is then left as it was.
        """
        if self._M_prev is None:
            raise ParameterError("DisturbanceObserver.update called before reset(q, qd)")
        q = np.asarray(q, np.float64)
        qd = np.asarray(qd, np.float64)
        tau = np.asarray(tau, np.float64)
        if q.shape != (3,) or qd.shape != (3,) or tau.shape != (3,):
            raise MeasurementError(f"observer inputs must have shape (3,), got q {q.shape}, qd {qd.shape}, "
                                   f"tau {tau.shape}")
        # own copies: they are kept for the next period
        M = np.array(self.arm_model.mass_matrix(q) if M is None else M, np.float64)
        n = np.array(self._nle(q, qd) if n is None else n, np.float64)
        if M.shape != (3, 3) or n.shape != (3,):
            raise MeasurementError(f"observer M must have shape (3, 3) and n (3,), got {M.shape} and {n.shape}")
        d_hat = self._d_hat.copy()
        if self.variant == "corrected":
            _step_corrected(self._M_prev, M, self._n_prev, n, tau, self._qd_prev, qd, d_hat, self.alpha, self.dt,
                            self._exact)
            z = self._z
        else:
            if qdd is None:
                qdd = (qd - self._qd_prev) / self.dt
            qdd = np.asarray(qdd, np.float64)
            if qdd.shape != (3,):
                raise MeasurementError(f"observer qdd must have shape (3,), got {qdd.shape}")
            z = self._z.copy()
            _step_printed(M, n, tau, qdd, z, d_hat, self.alpha, self.dt, self._exact)
        if not all(map(math.isfinite, d_hat.tolist())):
            raise MeasurementError(f"observer estimate is not finite: q={q}, qd={qd}, tau={tau}")
        self._z = z
        self._d_hat = d_hat
        self._qd_prev = qd.copy()
        self._M_prev = M
        self._n_prev = n
        return d_hat.copy()

    @staticmethod
    def _vector(name: str, v) -> np.ndarray:
        a = np.array(v, np.float64)
        if a.shape != (3,) or not np.isfinite(a).all():
            raise MeasurementError(f"observer {name} must be 3 finite numbers, got {v!r}")
        return a

    def __repr__(self) -> str:
        return (f"DisturbanceObserver(alpha={self.alpha} [kg*m^2/s], dt={self.dt} [s], method={self.method!r}, "
                f"variant={self.variant!r})")
