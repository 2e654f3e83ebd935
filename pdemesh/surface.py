"""Bloor-Wilson PDE surfaces in closed form (docs/theory.md, "The PDE surface").

X(u, v) in R^3, u in [0, 1], v in [0, 2 pi) periodic, solves (d_uu + a^2 d_vv)^3 X = 0:

    X = A_0(u) + sum_{n=1..N} A_n(u) cos(n v) + B_n(u) sin(n v)

with A_0 a quintic and A_n, B_n in the kernel of (D^2 - w^2)^3, w = a n. Each mode's six vector
coefficients come from X, X_u, X_uu at u = 0 and u = 1, which are set by sampled curves:

    u = 0:  X = p0,   X_u = s0 (d0 - p0),   X_uu = t0 (p0 - 2 d0 + c0)
    u = 1:  X = p1,   X_u = s1 (p1 - d1),   X_uu = t1 (p1 - 2 d1 + c1)

Two mode bases keep every 6x6 system well conditioned:

* w >= W_SWITCH: the boundary-layer basis (w u)^k e^{-w u}, (w (1-u))^k e^{-w (1-u)}, k = 0, 1, 2,
  bounded by 1 on [0, 1] (never forms e^{+w u}); rows and columns equilibrated.
* w < W_SWITCH (and the quintic mode 0, w = 0): the fundamental solutions about u = 1/2,
  phi_j^{(i)}(1/2) = delta_ij, as a Taylor series whose coefficients follow from the ODE
  y^(6) = 3 w^2 y^(4) - 3 w^4 y'' + w^6 y. They tend to (u - 1/2)^j / j! as w -> 0, so the basis
  never degenerates.

All modes and coordinates are solved in one batched ``numpy.linalg.solve``.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from math import factorial

import numpy as np
from threadpoolctl import ThreadpoolController

W_SWITCH = 2.0  # below this w the Taylor basis is used (condition numbers compared in tests)
N_TAYLOR = 48  # series terms; (W_SWITCH/2)^m / m! < 1e-40 at m = 48
_CHUNK = 2048  # scattered points evaluated per block (bounds temporary memory)
_BLAS = ThreadpoolController()


def _single_threaded(fn):
    """Run fn with one BLAS thread: its GEMMs are small, and on a busy machine OpenBLAS threads
    spin against each other (measured: 0.9 us/point on one thread, 7 us/point with two)."""

    @functools.wraps(fn)
    def wrapper(*args, **kwargs):
        with _BLAS.limit(limits=1, user_api="blas"):
            return fn(*args, **kwargs)

    return wrapper


@dataclass(frozen=True)
class SurfaceDerivatives:
    """X and its first and second partial derivatives, each of shape broadcast(u, v) + (3,)."""

    X: np.ndarray
    Xu: np.ndarray
    Xv: np.ndarray
    Xuu: np.ndarray
    Xuv: np.ndarray
    Xvv: np.ndarray

    def normal(self) -> np.ndarray:
        """Unit normal Xu x Xv / |Xu x Xv| (zero where the surface is singular)."""
        n = np.cross(self.Xu, self.Xv)
        norm = np.linalg.norm(n, axis=-1, keepdims=True)
        return np.divide(n, norm, out=np.zeros_like(n), where=norm > 0)


# ----------------------------------------------------------------------------------------------
# Mode bases: values and first two u-derivatives of six basis functions per mode
# ----------------------------------------------------------------------------------------------


def _taylor_coefficients(w: np.ndarray) -> np.ndarray:
    """EGF coefficients c[n, j, m] of the fundamental solutions about u = 1/2 (N_TAYLOR + 3 terms).

    phi_j(u) = sum_m c[j, m] (u - 1/2)^m / m!, with c[j, m] = delta_jm for m < 6 and
    c[m + 6] = 3 w^2 c[m + 4] - 3 w^4 c[m + 2] + w^6 c[m].
    """
    w = np.asarray(w, dtype=float)
    n_terms = N_TAYLOR + 3
    c = np.zeros((len(w), 6, n_terms))
    c[:, np.arange(6), np.arange(6)] = 1.0
    w2, w4, w6 = (w**2)[:, None], (w**4)[:, None], (w**6)[:, None]
    for m in range(n_terms - 6):
        c[:, :, m + 6] = 3 * w2 * c[:, :, m + 4] - 3 * w4 * c[:, :, m + 2] + w6 * c[:, :, m]
    return c


def _taylor_basis(coef: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(N, 3, P, 6): d^i/du^i phi_j(u) for i = 0, 1, 2 at points u (P,), modes from coef."""
    x = np.asarray(u, dtype=float) - 0.5
    m = np.arange(N_TAYLOR)
    inv_fact = np.array([1.0 / factorial(k) for k in m])
    powers = np.empty((len(x), N_TAYLOR))
    powers[:, 0] = 1.0
    powers[:, 1:] = x[:, None]
    np.cumprod(powers, axis=1, out=powers)
    powers *= inv_fact  # (P, K): (u - 1/2)^m / m!
    powers[np.abs(powers) < 1e-200] = 0.0  # subnormal floats would slow the GEMM 100-fold
    n = coef.shape[0]
    shifted = np.stack([coef[:, :, i : i + N_TAYLOR] for i in range(3)], axis=1)  # (N,3,6,K)
    vals = shifted.reshape(n * 18, N_TAYLOR) @ np.ascontiguousarray(powers.T)  # one GEMM
    return vals.reshape(n, 3, 6, len(x)).transpose(0, 1, 3, 2)


def _layer_basis(w: np.ndarray, u: np.ndarray) -> np.ndarray:
    """(N, 3, P, 6): boundary-layer basis f_k(w u), f_k(w (1 - u)), f_k(s) = s^k e^{-s}, k = 0..2.

    Derivatives d/du carry the factors w and w^2 (and a sign for the u = 1 layer).
    """
    u = np.asarray(u, dtype=float)[None, :]
    w = np.asarray(w, dtype=float)[:, None]
    out = np.empty((w.shape[0], 3, u.shape[1], 6))
    ww = w * w
    for side, s in enumerate((w * u, w * (1.0 - u))):
        e = np.exp(-s)
        se = s * e
        sse = s * se
        w1 = w if side == 0 else -w
        c = 3 * side
        out[:, 0, :, c], out[:, 0, :, c + 1], out[:, 0, :, c + 2] = e, se, sse
        out[:, 1, :, c] = -w1 * e
        out[:, 1, :, c + 1] = w1 * (e - se)
        out[:, 1, :, c + 2] = w1 * (2 * se - sse)
        out[:, 2, :, c] = ww * e
        out[:, 2, :, c + 1] = ww * (se - 2 * e)
        out[:, 2, :, c + 2] = ww * (2 * e - 4 * se + sse)
    return out


class _ModeBasis:
    """The six-function basis of every mode: Taylor for w < W_SWITCH, boundary-layer above.

    Modes are ordered by w, so the Taylor modes are a prefix of the list.
    """

    def __init__(self, w: np.ndarray):
        self.w = np.asarray(w, dtype=float)
        if np.any(np.diff(self.w) < 0):
            raise ValueError("mode frequencies must be sorted")
        self.n_taylor = int(np.count_nonzero(self.w < W_SWITCH))
        self.coef = _taylor_coefficients(self.w[: self.n_taylor])

    def __call__(self, u: np.ndarray) -> np.ndarray:
        """(N, 3, P, 6) values and u-derivatives at u (P,)."""
        u = np.asarray(u, dtype=float).ravel()
        parts = []
        if self.n_taylor:
            parts.append(_taylor_basis(self.coef, u))
        if self.n_taylor < len(self.w):
            parts.append(_layer_basis(self.w[self.n_taylor :], u))
        return parts[0] if len(parts) == 1 else np.concatenate(parts, axis=0)

    def boundary_matrix(self) -> np.ndarray:
        """(N, 6, 6): rows X, X_u, X_uu at u = 0 then at u = 1; columns the basis functions."""
        b = self(np.array([0.0, 1.0]))  # (N, 3, 2, 6)
        return np.concatenate([b[:, :, 0], b[:, :, 1]], axis=1)


def _solve_equilibrated(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """Solve the stack A x = B with row and column equilibration (A (N, 6, 6), B (N, 6, k))."""
    r = 1.0 / np.max(np.abs(A), axis=2, keepdims=True)
    Ar = A * r
    c = 1.0 / np.max(np.abs(Ar), axis=1, keepdims=True)
    return c.transpose(0, 2, 1) * np.linalg.solve(Ar * c, B * r)


def boundary_condition_number(w) -> np.ndarray:
    """2-norm condition numbers of the equilibrated 6x6 systems for modes w (diagnostics)."""
    A = _ModeBasis(np.atleast_1d(np.asarray(w, dtype=float))).boundary_matrix()
    Ar = A / np.max(np.abs(A), axis=2, keepdims=True)
    Ac = Ar / np.max(np.abs(Ar), axis=1, keepdims=True)
    return np.linalg.cond(Ac)


# ----------------------------------------------------------------------------------------------
# Boundary data
# ----------------------------------------------------------------------------------------------


def _pair(value, name: str) -> tuple[float, float]:
    arr = np.atleast_1d(np.asarray(value, dtype=float))
    if arr.shape == (1,):
        return float(arr[0]), float(arr[0])
    if arr.shape == (2,):
        return float(arr[0]), float(arr[1])
    raise ValueError(f"{name} must be a scalar or a pair (u=0, u=1), got shape {arr.shape}")


def boundary_data(p0, d0, c0, p1, d1, c1, s=1.0, t=1.0) -> np.ndarray:
    """(M, 6, 3) samples of X, X_u, X_uu at u = 0 and at u = 1 from the six curves."""
    s0, s1 = _pair(s, "s")
    t0, t1 = _pair(t, "t")
    return np.stack(
        [p0, s0 * (d0 - p0), t0 * (p0 - 2 * d0 + c0), p1, s1 * (p1 - d1), t1 * (p1 - 2 * d1 + c1)],
        axis=1,
    )


def _fourier(samples: np.ndarray, n_modes: int) -> np.ndarray:
    """(N + 1, 2, ...) cosine and sine coefficients of samples (M, ...) at v_k = 2 pi k / M."""
    M = samples.shape[0]
    F = np.fft.rfft(samples, axis=0)[: n_modes + 1]
    out = np.empty((n_modes + 1, 2) + samples.shape[1:])
    out[:, 0] = 2.0 * F.real / M
    out[:, 1] = -2.0 * F.imag / M
    out[0, 0] *= 0.5
    out[0, 1] = 0.0
    return out


def _trig_eval(coef: np.ndarray, v: np.ndarray, order: int) -> np.ndarray:
    """d^order/dv^order of sum_n coef[n,0] cos(nv) + coef[n,1] sin(nv) at v (P,) -> (P, ...)."""
    n = np.arange(coef.shape[0])
    nv = np.outer(v, n)
    c, s = np.cos(nv), np.sin(nv)
    # derivative of (cos, sin) of order k: n^k times a rotation by k * 90 degrees
    k = order % 4
    basis_c, basis_s = [(c, s), (-s, c), (-c, -s), (s, -c)][k]
    scale = n.astype(float) ** order
    return np.tensordot(basis_c * scale, coef[:, 0], axes=1) + np.tensordot(
        basis_s * scale, coef[:, 1], axes=1
    )


# ----------------------------------------------------------------------------------------------
# The surface
# ----------------------------------------------------------------------------------------------


class PDESurface:
    """Closed-form solution of (d_uu + a^2 d_vv)^3 X = 0 from sampled boundary curves.

    Attributes: ``a`` smoothing parameter, ``n_modes`` N, ``coefficients`` (N + 1, 2, 6, 3)
    basis coefficients per mode (index 1: cos, sin), ``w`` = a * n per mode.
    Build with :meth:`from_samples` or :meth:`from_curves`.
    """

    def __init__(self, coefficients: np.ndarray, a: float, remainder=None):
        self.coefficients = np.asarray(coefficients, dtype=float)
        self.a = float(a)
        self.n_modes = self.coefficients.shape[0] - 1
        self.w = self.a * np.arange(self.n_modes + 1)
        # modes whose coefficients vanish (to rounding) are skipped in evaluation
        mag = np.abs(self.coefficients).reshape(self.n_modes + 1, -1).max(axis=1)
        active = mag > 1e-15 * max(mag.max(), 1e-300)
        active[0] = True
        self._active = np.flatnonzero(active)
        self._basis = _ModeBasis(self.w[self._active])
        self._coef = self.coefficients[self._active]  # (Na, 2, 6, 3)
        self._coef6 = np.ascontiguousarray(self._coef.transpose(0, 2, 1, 3).reshape(-1, 6, 6))
        self._n = np.arange(self.n_modes + 1)[self._active].astype(float)
        self._remainder = remainder

    # -- construction ---------------------------------------------------------------------------

    @classmethod
    def from_samples(
        cls, p0, d0, c0, p1, d1, c1, *, a=1.0, s=1.0, t=1.0, modes=None, remainder=False
    ) -> PDESurface:
        """Surface from six curves, each (M, 3) sampled at v_k = 2 pi k / M.

        a: smoothing parameter (> 0); s, t: scalars or pairs (end u = 0, end u = 1) of the
        derivative conditions; modes: N (default and maximum floor((M - 1) / 2));
        remainder: add the Bloor-Wilson remainder so that the boundary data are met exactly at
        the sample points when N is truncated.
        """
        curves = [np.asarray(c, dtype=float) for c in (p0, d0, c0, p1, d1, c1)]
        M = curves[0].shape[0]
        for name, c in zip(("p0", "d0", "c0", "p1", "d1", "c1"), curves, strict=True):
            if c.ndim != 2 or c.shape[1] != 3:
                raise ValueError(f"curve {name} must be an (M, 3) array, got shape {c.shape}")
            if c.shape[0] != M:
                raise ValueError(f"curve {name} has {c.shape[0]} samples, p0 has {M}")
            if not np.all(np.isfinite(c)):
                raise ValueError(f"curve {name} has non-finite samples")
        if M < 3:
            raise ValueError(f"curves need at least 3 samples, got {M}")
        if not (np.isfinite(a) and a > 0):
            raise ValueError(f"smoothing parameter a must be > 0, got {a}")
        n_max = (M - 1) // 2
        N = n_max if modes is None else int(modes)
        if not 0 <= N <= n_max:
            raise ValueError(f"modes must be in [0, {n_max}] for {M} samples, got {modes}")
        return cls.from_boundary_data(boundary_data(*curves, s=s, t=t), a=a, modes=N,
                                      remainder=remainder)

    @classmethod
    def from_boundary_data(cls, data, *, a: float, modes: int, remainder=False) -> PDESurface:
        """Surface from the samples (M, 6, 3) of X, X_u, X_uu at u = 0 and u = 1
        (:func:`boundary_data`), N = ``modes`` checked by the caller. Linear in ``data`` for
        fixed ``a`` (pdemesh.container.gradients builds derivative surfaces with it)."""
        data = np.asarray(data, dtype=float)
        M, N = data.shape[0], int(modes)
        n_max = (M - 1) // 2
        G = _fourier(data, N)  # (N + 1, 2, 6, 3)
        A = _ModeBasis(a * np.arange(N + 1)).boundary_matrix()  # (N + 1, 6, 6)
        rhs = G.transpose(0, 2, 1, 3).reshape(N + 1, 6, 6)  # rows: BC; cols: (cos/sin, xyz)
        sol = _solve_equilibrated(A, rhs).reshape(N + 1, 6, 2, 3).transpose(0, 2, 1, 3)
        rem = None
        if remainder and N < n_max:
            v = 2 * np.pi * np.arange(M) / M
            truncated = np.stack([_trig_eval(G[:, :, i], v, 0) for i in range(6)], axis=1)
            rem = _Remainder(a * (N + 1), data - truncated)
        return cls(sol, a, rem)

    @classmethod
    def from_curves(cls, p0, d0, c0, p1, d1, c1, **kwargs) -> PDESurface:
        """Surface from six objects with a ``samples`` (M, 3) attribute (pdemesh.curves.Curve)."""
        return cls.from_samples(*(c.samples for c in (p0, d0, c0, p1, d1, c1)), **kwargs)

    # -- evaluation -----------------------------------------------------------------------------

    def _mode_functions(self, u: np.ndarray, order: int = 2) -> np.ndarray:
        """(Na, order + 1, P, 2, 3): A_n, B_n and their u-derivatives up to ``order`` at u (P,)."""
        B = self._basis(u)[:, : order + 1]  # (Na, k, P, 6)
        Na, k, P, _ = B.shape
        F = np.matmul(B.reshape(Na, k * P, 6), self._coef6)  # (Na, k P, 6)
        return F.reshape(Na, k, P, 2, 3)

    def derivatives(self, u, v) -> SurfaceDerivatives:
        """X, X_u, X_v, X_uu, X_uv, X_vv at broadcast (u, v), analytically."""
        return SurfaceDerivatives(*self._pointwise(u, v, second=True))

    def evaluate(self, u, v) -> np.ndarray:
        """X at broadcast (u, v): shape broadcast(u, v).shape + (3,)."""
        return self._pointwise(u, v, second=None)[0]

    def first_derivatives(self, u, v) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(X, X_u, X_v) at broadcast (u, v)."""
        return tuple(self._pointwise(u, v, second=False))

    @_single_threaded
    def _pointwise(self, u, v, second):
        """Stack of X [, Xu, Xv [, Xuu, Xuv, Xvv]] at broadcast (u, v), evaluated in chunks."""
        u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
        shape = u.shape
        uf, vf = u.ravel(), v.ravel()
        n_out = 1 if second is None else (3 if second is False else 6)
        out = np.empty((n_out, uf.size, 3))
        for lo in range(0, uf.size, _CHUNK):
            sl = slice(lo, lo + _CHUNK)
            out[:, sl] = self._scattered(uf[sl], vf[sl], n_out)
        return out.reshape((n_out,) + shape + (3,))

    def _scattered(self, u, v, n_out: int) -> np.ndarray:
        order = {1: 0, 3: 1, 6: 2}[n_out]
        F = self._mode_functions(u, order)  # (Na, k, P, 2, 3)
        nv = self._n[:, None] * v[None, :]
        c, s = np.cos(nv)[:, :, None], np.sin(nv)[:, :, None]  # (Na, P, 1)
        n = self._n[:, None, None]
        A, B = F[..., 0, :], F[..., 1, :]  # (Na, k, P, 3)
        out = [(A[:, 0] * c + B[:, 0] * s).sum(0)]
        if n_out > 1:
            out.append((A[:, 1] * c + B[:, 1] * s).sum(0))
            out.append((n * (B[:, 0] * c - A[:, 0] * s)).sum(0))
        if n_out > 3:
            out.append((A[:, 2] * c + B[:, 2] * s).sum(0))
            out.append((n * (B[:, 1] * c - A[:, 1] * s)).sum(0))
            out.append((-(n * n) * (A[:, 0] * c + B[:, 0] * s)).sum(0))
        out = np.stack(out)
        if self._remainder is not None:
            out += self._remainder.derivatives(u, v)[:n_out]
        return out

    @_single_threaded
    def evaluate_grid(self, u, v, *, derivatives: bool | str = False):
        """X on the tensor grid u (nu,) x v (nv,) by matrix products: (nu, nv, 3).

        derivatives=True returns a SurfaceDerivatives of (nu, nv, 3) arrays; "first" returns
        the tuple (X, Xu, Xv).
        """
        u = np.asarray(u, dtype=float).ravel()
        v = np.asarray(v, dtype=float).ravel()
        first = derivatives == "first"
        F = self._mode_functions(u, 1 if first else (2 if derivatives else 0))  # (Na,k,nu,2,3)
        nv = np.outer(self._n, v)
        T = np.concatenate([np.cos(nv), np.sin(nv)], axis=0)  # (2 Na, nv)
        n = self._n[:, None, None]

        def combine(Ac, As):  # (Na, nu, 3) cos/sin coefficient functions -> (nu, nv, 3)
            L = np.concatenate([Ac, As], axis=0)  # (2 Na, nu, 3)
            L = L.transpose(1, 2, 0).reshape(-1, L.shape[0])  # (nu 3, 2 Na)
            return (L @ T).reshape(len(u), 3, len(v)).transpose(0, 2, 1)

        A, B = F[..., 0, :], F[..., 1, :]
        out = [combine(A[:, 0], B[:, 0])]
        if first:
            out += [combine(A[:, 1], B[:, 1]), combine(n * B[:, 0], -n * A[:, 0])]
        elif derivatives:
            out += [
                combine(A[:, 1], B[:, 1]),
                combine(n * B[:, 0], -n * A[:, 0]),
                combine(A[:, 2], B[:, 2]),
                combine(n * B[:, 1], -n * A[:, 1]),
                combine(-n * n * A[:, 0], -n * n * B[:, 0]),
            ]
        if self._remainder is not None:
            uu, vv = np.meshgrid(u, v, indexing="ij")
            rem = self._remainder.derivatives(uu.ravel(), vv.ravel()).reshape(6, len(u), len(v), 3)
            out = [o + r for o, r in zip(out, rem, strict=False)]
        if first:
            return tuple(out)
        return SurfaceDerivatives(*out) if derivatives else out[0]

    def normal(self, u, v) -> np.ndarray:
        """Unit normal Xu x Xv at (u, v)."""
        return self.derivatives(u, v).normal()

    def boundary_residual(self, p0, d0, c0, p1, d1, c1, *, s=1.0, t=1.0) -> float:
        """Max relative misfit of X, X_u, X_uu at u = 0, 1 against the curves at their samples.

        Measured against the Fourier truncation of the data (what the modes can represent);
        with the remainder term, against the samples themselves.
        """
        data = boundary_data(*(np.asarray(c, float) for c in (p0, d0, c0, p1, d1, c1)), s, t)
        M = data.shape[0]
        v = 2 * np.pi * np.arange(M) / M
        if self._remainder is None:
            G = _fourier(data, self.n_modes)
            data = np.stack([_trig_eval(G[:, :, i], v, 0) for i in range(6)], axis=1)
        got = []
        for uu in (0.0, 1.0):
            d = self.derivatives(np.full(M, uu), v)
            got += [d.X, d.Xu, d.Xuu]
        got = np.stack(got, axis=1)
        scale = np.max(np.abs(data), axis=(0, 2), keepdims=True) + 1e-300
        return float(np.max(np.abs(got - data) / scale))


@_single_threaded
def evaluate_stack(surfaces, u, v) -> np.ndarray:
    """(k, P, 3): X of k surfaces with the same ``a`` and no remainder at the points (u, v)
    (P,), the mode basis computed once for the union of their modes (the derivative surfaces
    of one design: pdemesh.container.gradients)."""
    surfaces = list(surfaces)
    a = surfaces[0].a
    if any(sf.a != a or sf._remainder is not None for sf in surfaces):
        raise ValueError("evaluate_stack: surfaces need the same a and no remainder")
    modes = np.unique(np.concatenate([np.arange(sf.n_modes + 1)[sf._active]
                                      for sf in surfaces]))
    coef = np.zeros((len(modes), 2, 6, 3 * len(surfaces)))
    for k, sf in enumerate(surfaces):
        rows = np.searchsorted(modes, np.arange(sf.n_modes + 1)[sf._active])
        coef[rows, :, :, 3 * k:3 * k + 3] = sf._coef
    basis = _ModeBasis(a * modes)
    u, v = np.asarray(u, float).ravel(), np.asarray(v, float).ravel()
    out = np.empty((len(u), 3 * len(surfaces)))
    c6 = coef.transpose(0, 2, 1, 3).reshape(len(modes), 6, -1)  # (Na, 6, 2 * 3k)
    for lo in range(0, len(u), _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        F = np.matmul(basis(u[sl])[:, 0], c6).reshape(len(modes), -1, 2, 3 * len(surfaces))
        nv = modes[:, None] * v[None, sl]
        out[sl] = (F[:, :, 0] * np.cos(nv)[..., None] + F[:, :, 1] * np.sin(nv)[..., None]
                   ).sum(axis=0)
    return out.reshape(len(u), len(surfaces), 3).transpose(1, 0, 2)


class _Remainder:
    """Bloor-Wilson remainder: at each sampled v, the mode-(N+1) basis meets the residual data.

    Coefficients (M, 6, 3) per sample are interpolated around v by periodic cubic splines, so the
    surface meets the boundary data exactly at the samples and stays smooth between them.
    """

    def __init__(self, w: float, residual: np.ndarray):
        from scipy.interpolate import CubicSpline

        self.basis = _ModeBasis(np.array([w]))
        M = residual.shape[0]
        A = np.broadcast_to(self.basis.boundary_matrix(), (M, 6, 6))
        coef = _solve_equilibrated(np.ascontiguousarray(A), residual)  # (M, 6, 3)
        v = 2 * np.pi * np.arange(M + 1) / M
        ext = np.concatenate([coef, coef[:1]], axis=0).reshape(M + 1, 18)
        self.spline = CubicSpline(v, ext, bc_type="periodic")

    def derivatives(self, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        """(6, P, 3) contributions to X, Xu, Xv, Xuu, Xuv, Xvv."""
        B = self.basis(u)[0]  # (3, P, 6)
        vm = np.mod(v, 2 * np.pi)
        r = [self.spline(vm, k).reshape(-1, 6, 3) for k in range(3)]  # (P, 6, 3) each
        e = lambda b, c: np.einsum("pk,pkd->pd", b, c)
        return np.stack(
            [e(B[0], r[0]), e(B[1], r[0]), e(B[0], r[1]), e(B[2], r[0]), e(B[1], r[1]),
             e(B[0], r[2])]
        )
