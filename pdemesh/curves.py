"""Sampled closed boundary curves and their affine transforms (docs/theory.md, "Boundary curves
and curve files").

A curve holds M samples at v_k = 2 pi k / M (k = 0..M-1), shape (M, 3), in metres. Transforms
act about the curve's centroid c (the mean of its samples):

    T(x) = c + delta + R(rot_x, rot_y, rot_z) . S . (x - c),
    S = diag(scale * scale_r * scale_x, scale * scale_r * scale_y, scale * scale_z)

so ``scale_r`` is a radial dilation in the curve's xy-plane, angles are in degrees and
R = Rz Ry Rx (x first).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, fields, replace
from pathlib import Path

import numpy as np

from pdemesh.errors import InputError, InputWarning


@dataclass(frozen=True)
class Transform:
    """Translation (m), dilations (-) and rotations (degrees) about a curve's centroid."""

    dx: float = 0.0
    dy: float = 0.0
    dz: float = 0.0
    scale: float = 1.0
    scale_r: float = 1.0
    scale_x: float = 1.0
    scale_y: float = 1.0
    scale_z: float = 1.0
    rot_x: float = 0.0
    rot_y: float = 0.0
    rot_z: float = 0.0

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def with_value(self, name: str, value: float) -> Transform:
        if name not in self.field_names():
            raise KeyError(name)
        return replace(self, **{name: float(value)})

    def matrix(self) -> np.ndarray:
        """3x3 linear part R . S."""
        # np.radians, written out so that complex angles (a complex-step derivative) pass
        ax, ay, az = np.asarray([self.rot_x, self.rot_y, self.rot_z]) * (np.pi / 180.0)
        cx, sx = np.cos(ax), np.sin(ax)
        cy, sy = np.cos(ay), np.sin(ay)
        cz, sz = np.cos(az), np.sin(az)
        Rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
        Ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
        Rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
        g = self.scale
        S = np.diag([g * self.scale_r * self.scale_x, g * self.scale_r * self.scale_y,
                     g * self.scale_z])
        return Rz @ Ry @ Rx @ S

    def apply(self, samples: np.ndarray) -> np.ndarray:
        c = samples.mean(axis=0)
        return c + np.array([self.dx, self.dy, self.dz]) + (samples - c) @ self.matrix().T


@dataclass(frozen=True)
class Curve:
    """A closed curve sampled at v_k = 2 pi k / M; ``samples`` (M, 3) in metres."""

    samples: np.ndarray

    def __post_init__(self):
        s = np.asarray(self.samples, dtype=float)
        if s.ndim != 2 or s.shape[1] != 3 or s.shape[0] < 3:
            raise ValueError(f"curve samples must be (M >= 3, 3), got shape {s.shape}")
        if not np.all(np.isfinite(s)):
            raise ValueError("curve samples must be finite")
        s.setflags(write=False)
        object.__setattr__(self, "samples", s)

    @property
    def n_samples(self) -> int:
        return self.samples.shape[0]

    @property
    def centroid(self) -> np.ndarray:
        return self.samples.mean(axis=0)

    def transformed(self, transform: Transform) -> Curve:
        return Curve(transform.apply(self.samples))

    def resampled(self, m: int) -> Curve:
        """Trigonometric interpolation onto m samples (exact for band-limited curves)."""
        M = self.n_samples
        if m == M:
            return self
        F = np.fft.rfft(self.samples, axis=0)
        keep = (min(M, m) - 1) // 2 + 1  # modes below both Nyquist frequencies
        G = np.zeros((m // 2 + 1, 3), dtype=complex)
        G[:keep] = F[:keep]
        return Curve(np.fft.irfft(G, n=m, axis=0) * (m / M))

    def projected_area(self) -> float:
        """Signed area enclosed by the curve's projection on the xy-plane (m^2), spectrally.

        Positive for counter-clockwise curves seen from +z; exact for band-limited samples.
        """
        M = self.n_samples
        F = np.fft.rfft(self.samples[:, :2], axis=0) / M
        n = np.arange(F.shape[0])
        if M % 2 == 0:
            F = F[:-1]
            n = n[:-1]
        # area = 1/2 int (x y' - y x') dv = -4 pi sum_{n>0} n Im(conj(X_n) Y_n)
        return float(-4 * np.pi * np.sum(n * np.imag(np.conj(F[:, 0]) * F[:, 1])))


def _angles(m: int) -> np.ndarray:
    return 2 * np.pi * np.arange(m) / m


def circle(radius: float, center=(0.0, 0.0, 0.0), *, samples: int = 64) -> Curve:
    """Horizontal circle, counter-clockwise seen from +z."""
    return ellipse(radius, radius, center, samples=samples)


def ellipse(rx: float, ry: float, center=(0.0, 0.0, 0.0), *, angle: float = 0.0,
            samples: int = 64) -> Curve:
    """Horizontal ellipse with semi-axes rx, ry (m), major axis rotated by angle (degrees)."""
    if not (rx > 0 and ry > 0):
        raise ValueError(f"ellipse radii must be > 0, got {rx}, {ry}")
    v = _angles(samples)
    a = np.radians(angle)
    x, y = rx * np.cos(v), ry * np.sin(v)
    pts = np.c_[x * np.cos(a) - y * np.sin(a), x * np.sin(a) + y * np.cos(a), np.zeros(samples)]
    return Curve(pts + np.asarray(center, dtype=float))


def fourier(coefficients, center=(0.0, 0.0, 0.0), *, samples: int = 64) -> Curve:
    """Curve X(v) = center + sum_n a_n cos(n v) + b_n sin(n v).

    coefficients: (N, 2, 3) array, [n-1, 0] = a_n, [n-1, 1] = b_n for n = 1..N.
    """
    c = np.asarray(coefficients, dtype=float)
    if c.ndim != 3 or c.shape[1:] != (2, 3):
        raise ValueError(f"fourier coefficients must be (N, 2, 3), got shape {c.shape}")
    if 2 * c.shape[0] + 1 > samples:
        raise ValueError(f"{samples} samples cannot represent {c.shape[0]} Fourier modes")
    v = _angles(samples)
    n = np.arange(1, c.shape[0] + 1)
    pts = np.cos(np.outer(v, n)) @ c[:, 0] + np.sin(np.outer(v, n)) @ c[:, 1]
    return Curve(pts + np.asarray(center, dtype=float))


MIN_EXPONENT = 2.0  # a superellipse below it has infinite curvature where it crosses its axes


def superellipse(radius: float, center=(0.0, 0.0, 0.0), *, exponent: float = 4.0,
                 aspect: float = 1.0, angle: float = 0.0, samples: int = 64,
                 radial=None) -> Curve:
    """Horizontal superellipse |x / radius|^n + |y / (aspect radius)|^n = 1 (n = ``exponent``):
    2 is the ellipse, larger n a rounded rectangle, n -> inf the rectangle; ``angle`` (degrees)
    turns it about ``center``.

    Sampled at equal steps of the polar angle v of the round shape (aspect 1):
    r_n(v) = radius (|cos v|^n + |sin v|^n)^(-1/n), then stretched by ``aspect`` along its own
    y-axis. ``radial`` (M,) metres added to r_n(v) before the stretch (the ring's radial
    harmonics). The samples are affine in ``aspect`` and in ``radial``, not in ``exponent``
    (:func:`superellipse_exponent_derivative`).
    """
    if not (radius > 0 and aspect > 0):
        raise ValueError(f"superellipse radius and aspect must be > 0, got {radius}, {aspect}")
    if not exponent >= MIN_EXPONENT:
        raise ValueError(f"superellipse exponent must be >= {MIN_EXPONENT:g} (below, its "
                         f"curvature is infinite on its axes), got {exponent}")
    r = radius * _superellipse_radius(_angles(samples), exponent)
    if radial is not None:
        r = r + np.asarray(radial, dtype=float)
    return Curve(polar_ring(r, aspect=aspect, angle=angle, center=center))


def _superellipse_radius(v: np.ndarray, n: float) -> np.ndarray:
    """(|cos v|^n + |sin v|^n)^(-1/n), the polar radius of the unit superellipse."""
    return (np.abs(np.cos(v)) ** n + np.abs(np.sin(v)) ** n) ** (-1.0 / n)


def polar_ring(r: np.ndarray, *, aspect: float = 1.0, angle: float = 0.0,
               center=(0.0, 0.0, 0.0)) -> np.ndarray:
    """(M, 3) points r(v) (cos v, sin v) at v = 2 pi j / M, stretched by ``aspect`` along y and
    turned by ``angle`` (degrees) about ``center``: the superellipse's map, linear in r."""
    r = np.asarray(r, dtype=float)
    v = _angles(len(r))
    return _stretched(r[:, None] * np.c_[np.cos(v), np.sin(v)], aspect, angle, center)


def _stretched(xy: np.ndarray, aspect: float, angle: float, center) -> np.ndarray:
    """(M, 3) points: xy (M, 2) stretched by aspect along y, turned by angle, about center."""
    a = np.radians(angle)
    x, y = xy[:, 0], aspect * xy[:, 1]
    pts = np.c_[x * np.cos(a) - y * np.sin(a), x * np.sin(a) + y * np.cos(a), np.zeros(len(x))]
    return pts + np.asarray(center, dtype=float)


def superellipse_exponent_derivative(radius: float, *, exponent: float, aspect: float = 1.0,
                                     angle: float = 0.0, samples: int = 64) -> np.ndarray:
    """d(samples)/d(exponent) (M, 3) of :func:`superellipse`, analytically (m per unit n)."""
    v = _angles(samples)
    n = float(exponent)
    c, s = np.abs(np.cos(v)), np.abs(np.sin(v))
    g = c**n + s**n
    with np.errstate(divide="ignore", invalid="ignore"):
        gn = np.where(c > 0, c**n * np.log(np.where(c > 0, c, 1.0)), 0.0) + np.where(
            s > 0, s**n * np.log(np.where(s > 0, s, 1.0)), 0.0)  # dg/dn
    f = g ** (-1.0 / n)
    dr = radius * f * (np.log(g) / n**2 - gn / (n * g))
    return polar_ring(dr, aspect=aspect, angle=angle)


def radial_directions(samples: np.ndarray) -> np.ndarray:
    """(M, 3) unit vectors from the centroid of a ring to its samples, in the ring's best-fit
    plane: the directions of its radial harmonics. ValueError when a sample sits on the
    centroid (no radial direction)."""
    s = np.asarray(samples, dtype=float)
    d = s - s.mean(axis=0)
    normal = np.linalg.svd(d, full_matrices=False)[2][2]
    d = d - np.outer(d @ normal, normal)
    norm = np.linalg.norm(d, axis=1)
    if norm.min() <= 1e-9 * norm.max():
        raise ValueError("a ring sample lies on the ring's centroid: no radial direction")
    return d / norm[:, None]


def harmonic(k: int, kind: str, samples: int) -> np.ndarray:
    """cos(k v) or sin(k v) (``kind`` "cos" / "sin") at v_j = 2 pi j / samples, (M,)."""
    kv = k * _angles(samples)
    return np.cos(kv) if kind == "cos" else np.sin(kv)


class CurveFileWarning(InputWarning):
    """A curve file was read with a correction (a repeated closing sample dropped)."""


REPEAT = 1e-3  # samples closer than this many median steps are the same point
OPEN_GAP = 3.0  # a closing step longer than this many median steps: the curve is open


def closed_samples(data: np.ndarray, source: str = "curve") -> np.ndarray:
    """Check that samples (M, 3) go once around a closed curve at equal steps of v; return them
    with a repeated closing sample dropped (warns ``CurveFileWarning``).

    Rules (steps: distances between consecutive samples; median: their median):

    * last sample within REPEAT median steps of the first: a closing point written twice, as
      files of closed curves often do; dropped (else it would be one more sample at equal v).
    * any two samples within REPEAT median steps: InputError (duplicate sample).
    * closing step (last to first) longer than OPEN_GAP median steps: InputError (open curve).
      Samples at equal steps of v are spaced |X'(v)| dv, which varies slowly along a smooth
      curve (on any ellipse the longest step is at most sqrt(2) median steps), so the closing
      step is like the others; a curve missing a piece has a long one (a half circle of M
      samples: 2 (M - 1) / pi median steps).
    * the samples' polygon, projected on its best-fit plane, crosses itself, or turns back
      on itself: InputError (samples not in order around).
    """
    data = np.asarray(data, dtype=float)
    size = float(np.linalg.norm(np.ptp(data, axis=0)))
    if size == 0.0:
        raise InputError("all curve samples are the same point", source=source)
    step = np.linalg.norm(np.diff(data, axis=0), axis=1)
    median = float(np.median(step))
    gap = float(np.linalg.norm(data[-1] - data[0]))
    tol = REPEAT * median
    if gap <= tol and len(data) > 3:
        data, step = data[:-1], step[:-1]
        gap = float(np.linalg.norm(data[-1] - data[0]))
        warnings.warn(f"{source}: the last sample repeats the first; dropped it "
                      f"({len(data)} samples remain)", CurveFileWarning, stacklevel=3)
    if len(data) < 3:
        raise InputError(f"expected at least 3 distinct samples, got {len(data)}",
                         source=source)
    k = np.flatnonzero(step <= tol)
    if k.size:
        raise InputError(f"samples {k[0] + 1} and {k[0] + 2} coincide (distance {step[k[0]]:.3g}"
                         f" m, median spacing {median:.3g} m)", source=source)
    if gap > OPEN_GAP * median:
        raise InputError(f"curve is not closed: gap {gap:.3g} m between last and first sample "
                         f"(median spacing {median:.3g} m)", source=source)
    _check_order(data, tol, source)
    return data


def _check_order(data: np.ndarray, tol: float, source: str) -> None:
    """InputError when the closed polygon of the samples passes a point twice, turns back on
    itself, or (projected on its best-fit plane) crosses itself."""
    from scipy.spatial import cKDTree

    M = len(data)
    pairs = cKDTree(data).query_pairs(tol, output_type="ndarray")
    if len(pairs):
        i, j = sorted(pairs[0])
        raise InputError(f"samples {i + 1} and {j + 1} coincide: the curve passes a point "
                         f"twice", source=source)
    d = np.roll(data, -1, axis=0) - data  # closed polygon edges
    d_unit = d / np.linalg.norm(d, axis=1)[:, None]
    back = np.flatnonzero(np.einsum("ij,ij->i", d_unit, np.roll(d_unit, -1, axis=0)) < -0.99)
    if back.size:
        k = int(back[0])
        raise InputError(f"the curve turns back on itself at sample {(k + 1) % M + 1} "
                         f"(samples not in order around?)", source=source)
    if M < 4:
        return
    c = data - data.mean(axis=0)
    axes = np.linalg.svd(c, full_matrices=False)[2][:2]
    hit = first_crossing(c @ axes.T)  # (M, 2) on the best-fit plane
    if hit is not None:
        s, t = hit
        raise InputError(f"the curve crosses itself between samples {s + 1}-{s + 2} and "
                         f"{t + 1}-{(t + 1) % M + 1} (samples not in order around?)",
                         source=source)


def first_crossing(p: np.ndarray) -> tuple[int, int] | None:
    """The first pair (s, t), s < t, of non-adjacent edges of the closed polygon p (M, 2)
    that cross (edge i joins p[i] and p[i + 1 mod M]); None when the polygon is simple."""
    M = len(p)
    a, b = p, np.roll(p, -1, axis=0)
    cross = lambda o, q, r: (q[..., 0] - o[..., 0]) * (r[..., 1] - o[..., 1]) - (
        q[..., 1] - o[..., 1]) * (r[..., 0] - o[..., 0])
    eps = 1e-12 * float(np.ptp(p, axis=0).max()) ** 2
    idx = np.arange(M)
    for lo in range(0, M, 256):  # blocks of segments i against all j (bounded memory)
        i = idx[lo:lo + 256, None]
        ai, bi = a[i], b[i]
        o1, o2 = cross(ai, bi, a[None]), cross(ai, bi, b[None])
        o3, o4 = cross(a[None], b[None], ai), cross(a[None], b[None], bi)
        hit = (o1 * o2 < -eps * eps) & (o3 * o4 < -eps * eps)
        near = (np.abs(i - idx[None]) <= 1) | (np.abs(i - idx[None]) == M - 1)
        hit &= ~near
        if hit.any():
            ii, jj = np.argwhere(hit)[0]
            s, t = sorted((int(i[ii, 0]), int(jj)))
            return s, t
    return None


def from_file(path, *, samples: int | None = None) -> Curve:
    """Curve from a CSV (x, y, z per row; '#' comments; optional header) or .npy (M, 3) file.

    Rows are taken as samples at equal steps of v, once around a closed curve, in order; a
    last row repeating the first is dropped with a ``CurveFileWarning``; open curves,
    duplicate samples and samples out of order are ``InputError`` (:func:`closed_samples`).
    With ``samples`` they are resampled trigonometrically.
    """
    p = Path(path)
    if not p.is_file():
        raise InputError("curve file not found", source=str(p))
    try:
        if p.suffix.lower() == ".npy":
            data = np.load(p, allow_pickle=False)
        else:
            try:
                data = np.loadtxt(p, delimiter=",", comments="#", ndmin=2)
            except ValueError:
                data = np.loadtxt(p, delimiter=",", comments="#", ndmin=2, skiprows=1)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot read curve samples ({exc})", source=str(p)) from None
    data = np.asarray(data, dtype=float)
    if data.ndim != 2 or data.shape[1] != 3 or data.shape[0] < 3:
        raise InputError(f"expected rows of x, y, z (at least 3), got shape {data.shape}",
                         source=str(p))
    if not np.all(np.isfinite(data)):
        raise InputError("curve samples must be finite", source=str(p))
    curve = Curve(closed_samples(data, str(p)))
    return curve if samples is None else curve.resampled(samples)
