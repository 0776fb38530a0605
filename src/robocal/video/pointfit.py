"""Calibration points to ~0.01 px by their exact pixel response: crosses and round dots.

A printed reference cross's arms are thin lines — often one or two pixels wide — with sharp
edges (a pixel integrates the light falling on it), so their samples are aliased: the centre
of symmetry of the pixel values is off the true centre by a periodic function of the sub-pixel
phase, up to ≈ 0.07 px at a 1.5 px arm width (only whole-pixel widths are free of it), and the
bilinear resampling of :func:`~robocal.video.symmetry.snap_to_center` adds as much again; on
a stick end's small dot (a few px) the snap is off by 0.02–0.07 px. Here the pixels are fitted
by least squares with a model of what each pixel sees:

* :func:`locate_cross` — two straight bands (the arms), each pixel's value the band's area in
  it (a box of the band's width convolved with the pixel square's profile across the band, two
  boxes of widths ``|cos|`` and ``|sin|`` of its direction), the crossing their union, on the
  pixels around the crossing and beside the arms clear of their ends; the centre is where the
  two centre lines meet (true under perspective too, which maps lines to lines);
* :func:`locate_dot` — a disc on a uniform surround, its area in each pixel from the
  straight-edge response on quarter-pixel squares.

Both models are blurred by a fitted Gaussian (optics, demosaicing; 0 for a sharp image) and
start from the centre of symmetry. Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the
top-left pixel.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray
from scipy.optimize import least_squares
from scipy.special import ndtr

from robocal.errors import TrackingError
from robocal.video.symmetry import snap_to_center

__all__ = ["band_coverage", "locate_cross", "locate_dot"]

Array = NDArray[np.float64]

_ACROSS = 2.5  # px of background fitted on each side of an arm
_HALF_DIAGONAL = 0.5 * math.sqrt(2.0)  # a pixel reaches this far from its centre
_THINNER = np.array([1.0, 1.0, 0.8, 1.0, 1.0, 0.8, 1.0, 1.25, 1.0])  # a start: thinner, darker
_AGREE = 0.25  # px: farther from the centre of symmetry, the fit is not trusted (refused)
#: a fit whose RMS residual exceeds this fraction of its contrast is not of this feature
#: (a cross taken for a dot, a dot for a cross): refused
_MISFIT = 0.1


def _antiderivatives(x: Array, sigma: float) -> tuple[Array, Array, Array]:
    """The Gaussian-blurred unit step (σ px) and its first two antiderivatives (0 at −∞)."""
    z = x / sigma
    pdf = np.exp(-0.5 * z * z) / math.sqrt(2.0 * math.pi)
    g0 = ndtr(z)
    g1 = x * g0 + sigma * pdf
    g2 = 0.5 * ((x * x + sigma * sigma) * g0 + x * sigma * pdf)
    return g0, g1, g2


def _band(d: Array, width: float, angle: float, sigma: float) -> tuple[Array, Array]:
    """Coverage of a band and its derivatives by (d, width, the box widths' angle, σ), (4, n).

    The pixel square seen across the band is two boxes of widths ``a = |cos|``, ``b = |sin|``
    of its direction: coverage = Δ_w Δ_a Δ_b G₂(d) / (a b), Δ_h the central difference of
    step ``h`` and G₂ the blurred step's second antiderivative (∂G₂/∂σ = σ G₀, the heat
    equation).
    """
    ca, sa = math.cos(angle), math.sin(angle)
    a, b = max(abs(ca), 1e-3), max(abs(sa), 1e-3)
    s = max(sigma, 1e-4)
    total = np.zeros_like(d)
    grads = np.zeros((4, len(d)))  # ∂/∂d, ∂/∂w, ∂/∂a and ∂/∂b (summed later), ∂/∂σ
    d_ab = np.zeros((2, len(d)))
    for sw in (-1.0, 1.0):
        for s_a in (-1.0, 1.0):
            for s_b in (-1.0, 1.0):
                sign = sw * s_a * s_b
                g0, g1, g2 = _antiderivatives(d + 0.5 * (sw * width + s_a * a + s_b * b), s)
                total += sign * g2
                grads[0] += sign * g1
                grads[1] += 0.5 * sw * sign * g1
                d_ab[0] += 0.5 * s_a * sign * g1
                d_ab[1] += 0.5 * s_b * sign * g1
                grads[3] += sign * s * g0
    cover = total / (a * b)
    grads /= a * b
    d_ab /= a * b
    da = -sa * math.copysign(1.0, ca) if abs(ca) > 1e-3 else 0.0  # ∂a/∂angle
    db = ca * math.copysign(1.0, sa) if abs(sa) > 1e-3 else 0.0
    grads[2] = (d_ab[0] - cover / a) * da + (d_ab[1] - cover / b) * db
    return cover, grads


def band_coverage(d: Array, width: float, angle: float, sigma: float) -> Array:
    """The fraction of a pixel covered by a straight band (blurred), from its centre line.

    Parameters
    ----------
    d : ndarray of shape (n,)
        Signed distance of each pixel centre from the band's centre line — px.
    width : float
        Band width — px.
    angle : float
        Direction of the band — radians from ``u`` toward ``v``.
    sigma : float
        Gaussian blur — px (0: the exact area of the band inside the pixel square).

    Returns
    -------
    ndarray of shape (n,)
        In [0, 1].
    """
    return _band(np.asarray(d, dtype=float), width, angle, sigma)[0]


def _model(uv: Array, x: Array) -> tuple[Array, Array]:
    """Grey levels of the cross model at pixel centres ``uv`` (n, 2) and their Jacobian (n, 9).

    ``x = (ρ₁, α₁, w₁, ρ₂, α₂, w₂, level, contrast, σ)``; band k is the points p (from the
    rough centre) with (−sin αₖ, cos αₖ)·p = ρₖ. Where the bands cross, the union covers
    c₁ + c₂ − c₁c₂ — exact for sharp arms along the pixel axes (the coverages are then
    separable); the crossing pins down the ink's grey level, which arms narrower than a pixel
    do not show by themselves.
    """
    cover, jac = [], np.zeros((len(uv), 9))
    grads = []
    for k in (0, 1):
        rho, alpha, width = x[3 * k : 3 * k + 3]
        ca, sa = math.cos(alpha), math.sin(alpha)
        d = -sa * uv[:, 0] + ca * uv[:, 1] - rho
        t = ca * uv[:, 0] + sa * uv[:, 1]
        c, g = _band(d, width, alpha, x[8])
        cover.append(c)
        # ∂d/∂ρ = −1, ∂d/∂α = −t
        grads.append(np.stack([-g[0], -t * g[0] + g[2], g[1], g[3]]))
    union = cover[0] + cover[1] - cover[0] * cover[1]
    for k in (0, 1):
        keep = x[7] * (1.0 - cover[1 - k])
        jac[:, 3 * k : 3 * k + 3] = (keep * grads[k][:3]).T
        jac[:, 8] += keep * grads[k][3]
    jac[:, 6] = 1.0
    jac[:, 7] = union
    return x[6] + x[7] * union, jac


def _fit(uv: Array, values: Array, x0: Array, lower: Array, upper: Array) -> tuple[Array, float]:
    """Least squares of the cross model on the chosen pixels: parameters and RMS residual."""

    last: dict[bytes, tuple[Array, Array]] = {}

    def model(x: Array) -> tuple[Array, Array]:
        # the solver asks for the residual and then the Jacobian at the same x: one model
        key = x.tobytes()
        if key not in last:
            last.clear()
            last[key] = _model(uv, x)
        return last[key]

    def residual(x: Array) -> Array:
        return model(x)[0] - values

    def jacobian(x: Array) -> Array:
        return model(x)[1]

    res = least_squares(
        residual, x0, jac=jacobian, bounds=(lower, upper), x_scale="jac", max_nfev=200
    )
    if res.status < 0:
        raise TrackingError(f"the cross's arm fit failed ({res.message})")
    return res.x, float(np.sqrt(np.mean(res.fun**2)))


def _select(uv: Array, x: Array, reach: float) -> Array:
    """Pixels beside the arms (the crossing too) clear of the arm ends, shape (n,) bool."""
    near, end = np.zeros(len(uv), bool), np.zeros(len(uv), bool)
    blur = 2.0 * x[8]
    for k in (0, 1):
        rho, alpha, width = x[3 * k : 3 * k + 3]
        d = np.abs(-math.sin(alpha) * uv[:, 0] + math.cos(alpha) * uv[:, 1] - rho)
        t = np.abs(math.cos(alpha) * uv[:, 0] + math.sin(alpha) * uv[:, 1])
        inside = t <= reach - _HALF_DIAGONAL - blur
        near |= (d <= 0.5 * width + _ACROSS + blur) & inside
        end |= (d <= 0.5 * width + _HALF_DIAGONAL + blur) & ~inside
    return near & ~end


def locate_cross(
    gray: ArrayLike, uv: ArrayLike, radius: float, *, search: float = 4.0
) -> tuple[NDArray[np.float64], float]:
    """The centre of the cross near ``uv``: the meeting point of its two arms' centre lines.

    Parameters
    ----------
    gray : array_like of shape (height, width)
        The frame (grey levels; the mean of resting frames for less noise).
    uv : array_like of shape (2,)
        The clicked point — px (u right, v down, (0, 0) the centre of the top-left pixel).
    radius : float
        About the arms' length from the centre — px (their ends are found in the image and
        kept clear of). The centre of symmetry is first sought within 0.9 × that, which must
        stay on the cross's backing.
    search : float
        How far from ``uv`` the centre may be — px.

    Returns
    -------
    center : ndarray of shape (2,)
        px.
    rms : float
        Root-mean-square residual of the arm fit — grey levels (about the image noise).

    Raises
    ------
    TrackingError
        Nothing point-symmetric near ``uv`` (see :func:`snap_to_center`), or no cross there:
        no two arms, arms too short for their width, a fit that fails or that lands more than
        0.25 px from the centre of symmetry.

    Notes
    -----
    Arms narrower than a pixel, sharp and along the pixel axes, may lie wholly inside one
    pixel row: where inside it is then not in the image (±(1 − width) / 2 px). A fit farther
    than 0.25 px from the centre of symmetry is not trusted: a TrackingError says so (no
    silent return of the biased centre of symmetry).
    """
    img = np.asarray(gray, dtype=float)
    start = np.asarray(uv, dtype=float).reshape(2)
    rough, _ = snap_to_center(img, start, 0.9 * radius, search=search)
    r = math.ceil(radius) + 1
    iu, iv = round(rough[0]), round(rough[1])
    patch = img[iv - r : iv + r + 1, iu - r : iu + r + 1]
    if patch.shape != (2 * r + 1, 2 * r + 1):
        raise TrackingError(
            f"the cross at ({rough[0]:.1f}, {rough[1]:.1f}) px is cut by the border"
        )
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    rel = np.column_stack([xx.ravel() + iu - rough[0], yy.ravel() + iv - rough[1]])
    values = patch.ravel()
    dist = np.hypot(rel[:, 0], rel[:, 1])
    disc = dist <= radius
    # the backing's grey level: of the 5th and 95th percentiles the one nearer the median (the
    # arms cover less than half of the disc)
    lo_hi = np.percentile(values[disc], [5.0, 50.0, 95.0])
    level = float(lo_hi[2] if lo_hi[2] - lo_hi[1] < lo_hi[1] - lo_hi[0] else lo_hi[0])
    dev = np.abs(values - level)
    # the arms' directions: the 4-fold angular moment of the contrast (two perpendicular lines)
    ring = disc & (dist >= 1.5)
    moment = np.sum(dev[ring] * np.exp(4j * np.arctan2(rel[ring, 1], rel[ring, 0])))
    ink = values[disc][np.argmax(dev[disc])]
    if abs(moment) < 0.05 * dev[ring].sum() or abs(ink - level) < 1e-3:
        raise TrackingError(
            f"no cross at ({rough[0]:.1f}, {rough[1]:.1f}) px: no two arms crossing there"
        )
    alpha = 0.25 * float(np.angle(moment))
    # width: the contrast integrated across an arm over the peak contrast
    width = 1.0
    for _ in range(2):
        reach, across = _arms(rel, dev, alpha, width, radius)
        width = float(np.clip(across / abs(ink - level), 0.5, max(0.5, radius / 3.0)))
    x = np.array([0.0, alpha, width, 0.0, alpha + 0.5 * math.pi, width, level, ink - level, 0.0])
    turn, wide = 0.35, 3.0 * width + 1.0  # rad, px: how far the fit may stray from the estimates
    lo = np.array([-1.5, alpha - turn, 0.3, -1.5, x[4] - turn, 0.3, -np.inf, -np.inf, 0.0])
    hi = np.array([1.5, alpha + turn, wide, 1.5, x[4] + turn, wide, np.inf, np.inf, 1.5])
    rms = 0.0
    for k in range(2):  # the pixels are chosen with the estimates (sharp), then with the fit
        use = _select(rel, x if k else np.r_[x[:8], 0.0], reach)
        if np.count_nonzero(use) < 20 or reach < 0.5 * max(x[2], x[5]) + 1.0:
            raise TrackingError(
                f"the cross at ({rough[0]:.1f}, {rough[1]:.1f}) px has arms too short for their "
                f"width ({x[2]:.1f} px) within {radius:g} px: give a larger radius"
            )
        # arms about a pixel wide show little more than width × contrast: start from both
        # sides of that valley and keep the better fit
        starts = [x] if k else [x, x * _THINNER, x / _THINNER]
        fits = [_fit(rel[use], values[use], np.clip(x0, lo, hi), lo, hi) for x0 in starts]
        x, rms = min(fits, key=lambda f: f[1])
    normals = np.array([[-math.sin(x[1]), math.cos(x[1])], [-math.sin(x[4]), math.cos(x[4])]])
    meet = np.linalg.solve(normals, x[[0, 3]])
    # a fit far from the centre of symmetry is degenerate (arms of ~1 px at a half-pixel phase)
    what = ("cross", "its arms' fit", "a cross with straight arms crossing near perpendicular")
    return _accepted(rough, meet, start, search, what, (rms, float(x[7]))), rms


def _arms(rel: Array, dev: Array, alpha: float, width: float, radius: float) -> tuple[float, float]:
    """How far the shortest half-arm reaches (px, at most ``radius``) and the arms' contrast
    integrated across them (grey levels × px).

    Along each half-arm the contrast of a strip across it, per px of length, is taken between
    ``width`` and ``radius / 2`` from the centre; the contrast beyond, over that, is the length
    left.
    """
    ends, across = [], []
    for direction in (alpha, alpha + 0.5 * math.pi):
        d = -math.sin(direction) * rel[:, 0] + math.cos(direction) * rel[:, 1]
        t = math.cos(direction) * rel[:, 0] + math.sin(direction) * rel[:, 1]
        on = np.abs(d) <= 0.5 * width + 1.5
        for side in (-1.0, 1.0):
            ts = side * t
            t0 = 0.5 * width + 1.0
            t1 = max(t0 + 1.0, 0.5 * radius)
            per_px = dev[on & (ts >= t0) & (ts < t1)].sum() / (t1 - t0)
            beyond = dev[on & (ts >= t0)].sum()
            ends.append(t0 + beyond / per_px if per_px > 0 else 0.0)
            across.append(per_px)
    return min(radius, *ends), float(np.median(across))


_SUB = 4  # sub-squares per pixel side for a disc's edge (its curvature within one: ≤ 0.01 px²/R)


def _edge(s: Array, a: Array, b: Array, sigma: float) -> Array:
    """Coverage of squares by a half-plane: distance ``s`` (px, > 0 inside) of their centres
    from its edge, ``a``, ``b`` the widths of their profile across it (``|cos|``, ``|sin|`` ×
    their side)."""
    a = np.maximum(a, 1e-4)
    b = np.maximum(b, 1e-4)
    sig = max(sigma, 1e-4)
    total = np.zeros_like(s)
    for sa in (-1.0, 1.0):
        for sb in (-1.0, 1.0):
            total += sa * sb * _antiderivatives(s + 0.5 * (sa * a + sb * b), sig)[2]
    return total / (a * b)


def _disc_coverage(uv: Array, center: Array, radius: float, sigma: float) -> Array:
    """Fraction of each pixel (centres ``uv`` (n, 2), px) inside a disc, blurred by σ px."""
    f = (np.arange(_SUB) + 0.5) / _SUB - 0.5
    off = np.stack(np.meshgrid(f, f), axis=-1).reshape(-1, 2)
    q = uv[:, None, :] + off[None, :, :] - center  # (n, SUB², 2)
    rho = np.maximum(np.hypot(q[..., 0], q[..., 1]), 1e-9)
    h = 1.0 / _SUB
    cover = _edge(radius - rho, h * np.abs(q[..., 0]) / rho, h * np.abs(q[..., 1]) / rho, sigma)
    return cover.mean(axis=1)


def locate_dot(
    gray: ArrayLike, uv: ArrayLike, radius: float, *, search: float = 4.0
) -> tuple[NDArray[np.float64], float]:
    """The centre of a sharp round dot on a uniform surround (a stick end's dot in its ring).

    The pixels within ``radius`` of the centre are fitted by least squares with the dot's
    pixel response: the disc's area in each pixel (from its edge's straight-edge response on
    quarter-pixel squares — exact to ~10⁻⁴ of the contrast for radii of a pixel and more),
    blurred by a fitted Gaussian, over the surround's grey level.

    Parameters
    ----------
    gray : array_like of shape (height, width)
        The frame (grey levels; the mean of resting frames for less noise).
    uv : array_like of shape (2,)
        The clicked point — px (u right, v down, (0, 0) the centre of the top-left pixel).
    radius : float
        How far the uniform surround reaches from the centre — px (a stick end's ring radius);
        the dot must be smaller, by a pixel at least.
    search : float
        How far from ``uv`` the centre may be — px.

    Returns
    -------
    center : ndarray of shape (2,)
        px.
    rms : float
        Root-mean-square residual of the fit — grey levels.

    Raises
    ------
    TrackingError
        Nothing point-symmetric near ``uv`` (see :func:`snap_to_center`), no dot inside the
        surround, a fit that does not converge or that lands more than 0.25 px from the
        centre of symmetry.
    """
    img = np.asarray(gray, dtype=float)
    start = np.asarray(uv, dtype=float).reshape(2)
    rough, _ = snap_to_center(img, start, max(2.0, 0.7 * radius), search=search)
    r = math.ceil(radius) + 1
    iu, iv = round(rough[0]), round(rough[1])
    patch = img[iv - r : iv + r + 1, iu - r : iu + r + 1]
    if patch.shape != (2 * r + 1, 2 * r + 1):
        raise TrackingError(f"the dot at ({rough[0]:.1f}, {rough[1]:.1f}) px is cut by the border")
    yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
    rel = np.column_stack([xx.ravel() + iu - rough[0], yy.ravel() + iv - rough[1]])
    values = patch.ravel()
    dist = np.hypot(rel[:, 0], rel[:, 1])
    use = dist <= radius - _HALF_DIAGONAL
    rim = use & (dist >= radius - _HALF_DIAGONAL - 1.0)
    if np.count_nonzero(use) < 9 or not rim.any():
        raise TrackingError(f"the dot's surround ({radius:g} px) is too small to fit its edge")
    level = float(np.median(values[rim]))
    peak = float(values[np.argmin(dist)])
    if abs(peak - level) < 1e-3:
        raise TrackingError(f"no dot at ({rough[0]:.1f}, {rough[1]:.1f}) px: no contrast")
    area = float(np.sum((values[use] - level) / (peak - level)))
    size = float(np.clip(math.sqrt(max(area, 0.1) / math.pi), 0.3, radius - 1.0))
    p, v = rel[use], values[use]

    def residual(x: Array) -> Array:
        return x[3] + x[4] * _disc_coverage(p, x[:2], x[2], x[5]) - v

    x0 = np.array([0.0, 0.0, size, level, peak - level, 0.0])
    lo = np.array([-1.5, -1.5, 0.3, -np.inf, -np.inf, 0.0])
    hi = np.array([1.5, 1.5, radius - 0.5, np.inf, np.inf, 1.5])
    res = least_squares(residual, np.clip(x0, lo, hi), bounds=(lo, hi), x_scale="jac")
    if res.status < 0:
        raise TrackingError(f"the dot's edge fit failed ({res.message})")
    what = ("dot", "its edge fit", "a round dot on a uniform surround")
    rms = float(np.sqrt(np.mean(res.fun**2)))
    return _accepted(rough, res.x[:2], start, search, what, (rms, float(res.x[4]))), rms


def _accepted(
    rough: Array,
    meet: Array,
    start: Array,
    search: float,
    what: tuple[str, str, str],
    misfit: tuple[float, float],
) -> NDArray[np.float64]:
    """``rough + meet`` (px), refused when the fit's RMS residual exceeds ``_MISFIT`` of its
    contrast (``misfit``: both grey levels), or it strayed from the centre of symmetry
    ``rough`` by more than ``_AGREE``, or the centre from the click ``start`` by ``search``.

    ``what``: the feature's name, its fit's and what it is expected to be (for the message).
    """
    kind, fit, expected = what
    rms, contrast = misfit
    if not rms <= _MISFIT * abs(contrast):
        raise TrackingError(
            f"the {kind} near ({rough[0]:.1f}, {rough[1]:.1f}) px: {fit} leaves "
            f"{rms:.3g} grey levels RMS, {rms / max(abs(contrast), 1e-12):.0%} of its contrast "
            f"(expected ≤ {_MISFIT:.0%}); is it {expected}?"
        )
    if np.linalg.norm(meet) > _AGREE:
        raise TrackingError(
            f"the {kind} near ({rough[0]:.1f}, {rough[1]:.1f}) px: {fit} lands "
            f"{np.linalg.norm(meet):.2f} px from its centre of symmetry (expected ≤ {_AGREE} px); "
            f"is it {expected}?"
        )
    center = rough + meet
    if np.linalg.norm(center - start) > search:
        raise TrackingError(
            f"no {kind} centre within {search:g} px of ({start[0]:.1f}, {start[1]:.1f})"
        )
    return center
