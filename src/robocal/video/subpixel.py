"""Sub-pixel estimators: the NCC peak fit, exact spline resampling and translation refinement.

A quadratic fit to the 3 × 3 neighbourhood of a normalised-cross-correlation peak is biased
toward whole pixels ("pixel locking", a periodic function of the sub-pixel phase, up to a few
hundredths of a pixel). :func:`refine_translation` removes that bias: it resamples the image
through its cubic B-spline interpolant (:class:`SplineImage`) — an exact translation, with no
interpolation table (``cv2.warpAffine``/``cv2.remap`` quantise positions to 1/32 px) and a far
flatter frequency response than cubic convolution — and solves for translation, gain and offset
by Gauss–Newton with the analytic derivative of the interpolant, with robust (Tukey) weights.

Pixels: ``u`` right, ``v`` down, (0, 0) the centre of the top-left pixel. A patch of shape
``(2h + 1, 2h + 1)`` "at" ``(u, v)`` holds the image at ``(u + j − h, v + i − h)`` in row ``i``,
column ``j``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import cv2
import numpy as np
from numpy.typing import NDArray

from robocal.errors import InputError

__all__ = [
    "SPLINE_MARGIN",
    "RefineResult",
    "SplineImage",
    "bspline_weights",
    "disc_weights",
    "quadratic_peak",
    "refine_translation",
    "spline_margin",
    "weighted_ncc",
]

# 3 × 3 least-squares quadratic f = c0 + c1 x + c2 y + c3 x² + c4 x y + c5 y² (x right, y down).
_YY, _XX = np.mgrid[-1:2, -1:2]
_QUAD_DESIGN = np.column_stack(
    [np.ones(9), _XX.ravel(), _YY.ravel(), _XX.ravel() ** 2, (_XX * _YY).ravel(), _YY.ravel() ** 2]
)
_QUAD_PINV = np.linalg.pinv(_QUAD_DESIGN)  # (6, 9), SVD-based, computed once


def quadratic_peak(surface: NDArray, row: int, col: int) -> tuple[float, float]:
    """Sub-pixel offset of a peak from a 2-D quadratic least-squares fit on its 3 × 3 neighbours.

    Parameters
    ----------
    surface : ndarray of shape (H, W)
        Score surface (e.g. from ``cv2.matchTemplate``); larger is better.
    row, col : int
        Integer location of the maximum; must not lie on the border of ``surface``.

    Returns
    -------
    (du, dv) : tuple of float
        Offset of the fitted maximum from ``(col, row)`` — px, each clipped to [−1, 1]. When the
        fitted quadratic has no maximum (not negative definite), the separable 1-D parabola
        offsets are returned instead.
    """
    patch = np.asarray(surface[row - 1 : row + 2, col - 1 : col + 2], dtype=float).ravel()
    c = _QUAD_PINV @ patch
    # stationary point: [[2a, b], [b, 2c]] · (du, dv) = −(gu, gv), a 2 × 2 solve by Cramer
    huu, huv, hvv = 2.0 * float(c[3]), float(c[4]), 2.0 * float(c[5])
    gu, gv = float(c[1]), float(c[2])
    det = huu * hvv - huv * huv
    if huu < 0.0 and det > 0.0:
        du = (-gu * hvv + gv * huv) / det
        dv = (-gv * huu + gu * huv) / det
    else:  # separable parabolas through the row and the column of the peak
        p = patch.reshape(3, 3)
        den_u = p[1, 0] - 2.0 * p[1, 1] + p[1, 2]
        den_v = p[0, 1] - 2.0 * p[1, 1] + p[2, 1]
        du = 0.5 * (p[1, 0] - p[1, 2]) / den_u if den_u < 0.0 else 0.0
        dv = 0.5 * (p[0, 1] - p[2, 1]) / den_v if den_v < 0.0 else 0.0
    return min(max(du, -1.0), 1.0), min(max(dv, -1.0), 1.0)


_Z1 = math.sqrt(3.0) - 2.0  # pole of the cubic B-spline prefilter
_FIR_HALF = 8  # the recursive prefilter truncated to 17 taps: |z1|^8 ≈ 3e-5
_PREFILTER = (math.sqrt(3.0) * _Z1 ** np.abs(np.arange(-_FIR_HALF, _FIR_HALF + 1))).astype(
    np.float32
)
_PREFILTER /= _PREFILTER.sum()
SPLINE_MARGIN = _FIR_HALF + 2
"""Pixels a :class:`SplineImage` rectangle needs beyond a patch to be free of border effects."""


def spline_margin(smooth: float = 0.0) -> int:
    """:data:`SPLINE_MARGIN` plus the reach of the optional Gaussian smoothing — px."""
    return SPLINE_MARGIN + (math.ceil(3.0 * smooth) if smooth > 0.0 else 0)


@lru_cache(maxsize=16)
def _kernel(smooth: float) -> NDArray[np.float32]:
    """The prefilter, convolved with a Gaussian of standard deviation ``smooth`` px if > 0."""
    if smooth <= 0.0:
        return _PREFILTER
    r = math.ceil(3.0 * smooth)
    g = np.exp(-0.5 * (np.arange(-r, r + 1) / smooth) ** 2)
    k = np.convolve(_PREFILTER.astype(float), g / g.sum())
    return (k / k.sum()).astype(np.float32)


def bspline_weights(frac: float) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Cubic B-spline weights of taps −1, 0, 1, 2 for a fractional position.

    Parameters
    ----------
    frac : float
        Fractional part in [0, 1) of the sampling position — px.

    Returns
    -------
    w, dw : ndarray of shape (4,)
        The weights (they sum to 1) and their derivatives with respect to ``frac`` (1/px).
    """
    f = frac
    g = 1.0 - f
    f2 = f * f
    f3 = f2 * f
    w = np.array([g * g * g, 3.0 * f3 - 6.0 * f2 + 4.0, -3.0 * f3 + 3.0 * f2 + 3.0 * f + 1.0, f3])
    w /= 6.0
    dw = np.array([-3.0 * g * g, 9.0 * f2 - 12.0 * f, -9.0 * f2 + 6.0 * f + 3.0, 3.0 * f2]) / 6.0
    return w, dw


@lru_cache(maxsize=64)
def _band_selector(n: int) -> NDArray[np.float64]:
    """Array (4, n·(n + 3)): tap k of row i of an (n, n + 3) band matrix sits at (i, i + k)."""
    sel = np.zeros((4, n, n + 3))
    idx = np.arange(n)
    for k in range(4):
        sel[k, idx, idx + k] = 1.0
    sel = sel.reshape(4, -1)
    sel.setflags(write=False)
    return sel


def _band(n: int, w: NDArray) -> NDArray[np.float64]:
    """Matrix (n, n + 3) with row i holding the 4 weights ``w`` in columns i .. i + 3."""
    return (w @ _band_selector(n)).reshape(n, n + 3)


class SplineImage:
    """A rectangle of a gray image as cubic B-spline coefficients, for exact sub-pixel sampling.

    The coefficients come from the pixels by the B-spline prefilter (its recursive filter
    applied as a 17-tap FIR, truncation error ≈ 3·10⁻⁵ of the contrast), so the spline
    interpolates the pixel values. Its frequency response is much flatter than that of cubic
    convolution, which removes most of the interpolation bias of registration (≈ 10⁻³ px on a
    marker edge blurred by σ ≥ 0.8 px). Samples within :data:`SPLINE_MARGIN` px of a side of the
    rectangle that is not an image border carry a small error: take the rectangle that much
    larger than the patches to be sampled.

    Parameters
    ----------
    image : ndarray of shape (H, W)
        Gray image (any real dtype).
    x0, y0, x1, y1 : int
        The rectangle ``image[y0:y1, x0:x1]`` — px (clipped to the image).
    smooth : float
        Standard deviation of a Gaussian applied before the prefilter (folded into its FIR)
        — px; 0 for none. Smoothing a sharp, aliased edge removes most of the interpolation
        bias that remains; the rectangle then needs :func:`spline_margin` px of margin.
    """

    def __init__(
        self, image: NDArray, x0: int, y0: int, x1: int, y1: int, *, smooth: float = 0.0
    ) -> None:
        h, w = image.shape[:2]
        self.x0, self.y0 = max(int(x0), 0), max(int(y0), 0)
        self.x1, self.y1 = min(int(x1), w), min(int(y1), h)
        if self.x1 - self.x0 < 4 or self.y1 - self.y0 < 4:
            raise InputError(f"rectangle [{x0}:{x1}, {y0}:{y1}] is empty inside a {w}×{h} image")
        block = np.asarray(image[self.y0 : self.y1, self.x0 : self.x1], dtype=np.float32)
        kernel = _kernel(smooth)
        self.coeffs = cv2.sepFilter2D(
            block, cv2.CV_32F, kernel, kernel, borderType=cv2.BORDER_REFLECT_101
        )

    def contains(self, u: float, v: float, half: int) -> bool:
        """Whether a ``(2·half + 1)²`` patch at ``(u, v)`` (image coordinates, px) fits."""
        return (
            self.x0 + half + 1 <= u < self.x1 - half - 2
            and self.y0 + half + 1 <= v < self.y1 - half - 2
        )

    def sample(
        self, u: float, v: float, half: int, *, gradient: bool = False
    ) -> tuple[NDArray[np.float64], NDArray[np.float64] | None, NDArray[np.float64] | None]:
        """The spline sampled on a ``(2·half + 1)²`` grid centred at ``(u, v)``.

        Parameters
        ----------
        u, v : float
            Patch centre in image coordinates — px (see :meth:`contains`).
        half : int
            Half size of the patch — px.
        gradient : bool
            Also return the derivatives of the patch with respect to ``u`` and ``v``.

        Returns
        -------
        patch : ndarray of shape (2·half + 1, 2·half + 1)
        d_du, d_dv : ndarray of shape (2·half + 1, 2·half + 1) or None
            ∂patch/∂u and ∂patch/∂v — gray levels per px (``None`` unless ``gradient``).

        Raises
        ------
        InputError
            When the patch leaves the rectangle (check :meth:`contains` first).
        """
        if not self.contains(u, v, half):
            raise InputError(
                f"patch at ({u:.2f}, {v:.2f}) with half size {half} leaves the "
                f"rectangle [{self.x0}:{self.x1}, {self.y0}:{self.y1}]"
            )
        n = 2 * half + 1
        iu, iv = math.floor(u), math.floor(v)
        bx, by = iu - half - 1 - self.x0, iv - half - 1 - self.y0
        block = self.coeffs[by : by + n + 3, bx : bx + n + 3].astype(float)
        wu, dwu = bspline_weights(u - iu)
        wv, dwv = bspline_weights(v - iv)
        mv = _band(n, wv)
        rows = block @ _band(n, wu).T  # (n + 3, n): the horizontal pass
        patch = mv @ rows
        if not gradient:
            return patch, None, None
        d_du = mv @ (block @ _band(n, dwu).T)
        d_dv = _band(n, dwv) @ rows
        return patch, d_du, d_dv


@lru_cache(maxsize=64)
def disc_weights(half: int, radius: float | None = None) -> NDArray[np.float64]:
    """Weights of shape (2·half + 1, 2·half + 1): 1 inside a disc, a 1-px linear rim, 0 outside.

    Parameters
    ----------
    half : int
        Half size of the square — px.
    radius : float, optional
        Disc radius — px (default ``half + 0.5``).

    Returns
    -------
    ndarray of shape (2·half + 1, 2·half + 1)
        Read-only (cached).
    """
    r = half + 0.5 if radius is None else radius
    y, x = np.mgrid[-half : half + 1, -half : half + 1]
    w = np.clip(r + 0.5 - np.hypot(x, y), 0.0, 1.0)
    w.setflags(write=False)
    return w


def weighted_ncc(a: NDArray, b: NDArray, w: NDArray) -> float:
    """Weighted normalised cross-correlation of two patches of one shape; NaN when one is flat."""
    sw = w.sum()
    da = a - (w * a).sum() / sw
    db = b - (w * b).sum() / sw
    num = (w * da * db).sum()
    den = math.sqrt((w * da * da).sum() * (w * db * db).sum())
    return float(num / den) if den > 0.0 else math.nan


@dataclass(frozen=True, eq=False)
class RefineResult:
    """Outcome of :func:`refine_translation`.

    Attributes
    ----------
    u, v : float
        Refined position of the template centre — px.
    gain, offset : float
        Photometric model ``patch ≈ gain · template + offset`` (gray levels).
    sigma : float
        Formal standard deviation of each coordinate — px: residual variance × (JᵀWJ)⁻¹ from
        the SVD of the weighted Jacobian. It ignores spatially correlated noise
        (compression, template noise), so it is optimistic.
    score : float
        NCC between the template and the image resampled at the result, weighted by the
        disc weights only (not the robust weights), so occlusion lowers it.
    iterations : int
        Gauss–Newton steps taken.
    converged : bool
        Whether the last step was shorter than the tolerance.
    patch : ndarray of shape (2h + 1, 2h + 1)
        The image resampled at the last evaluated position (aligned with the template).
    inlier : ndarray of shape (2h + 1, 2h + 1)
        Robust weight of each pixel in [0, 1] (all 1 without ``robust``).
    """

    u: float
    v: float
    gain: float
    offset: float
    sigma: float
    score: float
    iterations: int
    converged: bool
    patch: NDArray[np.float64]
    inlier: NDArray[np.float64]


_TUKEY_C = 4.685
_MAX_REWEIGHT = 2  # robust reweighting rounds after convergence
_SCALE_FLOOR = 0.1  # robust scale ≥ this fraction of the template contrast × gain


def refine_translation(
    image: SplineImage,
    template: NDArray,
    u0: float,
    v0: float,
    *,
    weights: NDArray | None = None,
    robust: bool = True,
    max_iter: int = 10,
    tol: float = 0.05,
    max_shift: float = 2.0,
) -> RefineResult | None:
    """Sub-pixel position of ``template`` in ``image`` by Gauss–Newton from ``(u0, v0)``.

    Minimises Σ w · (I(x + p) − g·T(x) − o)² over the translation ``p``, the gain ``g`` and the
    offset ``o``, with ``I`` the image's B-spline interpolant and its exact derivative. With
    ``robust``, once converged, pixels whose residual exceeds 4.685 robust scales (median
    absolute deviation, never below 10 % of the template contrast) trigger Tukey-biweight
    reweighting and further steps (at most twice): a thin occluder (a link, a cable) crossing
    the patch then does not pull the estimate, and a clean patch costs nothing extra.

    Parameters
    ----------
    image : SplineImage
        The frame (or a rectangle of it that holds the patch and its margin).
    template : ndarray of shape (2h + 1, 2h + 1)
        Reference patch; its centre pixel is the tracked point.
    u0, v0 : float
        Start position of the template centre in ``image`` — px.
    weights : ndarray of shape (2h + 1, 2h + 1), optional
        Pixel weights (default :func:`disc_weights`).
    robust : bool
        Use Tukey reweighting (see above).
    max_iter : int
        Maximum number of Gauss–Newton steps (≥ 1).
    tol : float
        Converged when a step is shorter than this — px. Gauss–Newton contracts the error by
        ≈ 50× per step here, so the error left after a step of 0.05 px is ≈ 10⁻³ px; the
        returned patch is carried over the last step to first order.
    max_shift : float
        Give up (return ``None``) when the estimate moves farther than this from the start — px.

    Returns
    -------
    RefineResult or None
        ``None`` when the patch leaves the rectangle, the problem is degenerate (flat patch)
        or the estimate runs away.
    """
    if max_iter < 1:
        raise InputError(f"expected max_iter >= 1, got {max_iter}")
    tpl = np.asarray(template, dtype=float)
    shape = tpl.shape
    half = (shape[0] - 1) // 2
    w_base = (disc_weights(half) if weights is None else np.asarray(weights, dtype=float)).ravel()
    inside = w_base > 0.0
    t_flat = tpl.ravel()
    ones = np.ones_like(t_flat)
    t_in = t_flat[inside]
    contrast = float(t_in.max() - t_in.min())
    u, v = float(u0), float(v0)
    w = w_base
    converged = False
    reweighted = 0
    for it in range(1, max_iter + 1):  # noqa: B007  (reported as iterations)
        if not image.contains(u, v, half):
            return None
        patch, d_du, d_dv = image.sample(u, v, half, gradient=True)
        jac = np.column_stack([d_du.ravel(), d_dv.ravel(), t_flat, ones])  # type: ignore[union-attr]
        r = patch.ravel()
        sw = np.sqrt(w)
        u_svd, s_vals, vt = np.linalg.svd(jac * sw[:, None], full_matrices=False)
        if not s_vals[-1] > 1e-9 * s_vals[0]:
            return None
        sol = vt.T @ ((u_svd.T @ (r * sw)) / s_vals)
        # linearised model patch(p + Δ) ≈ patch(p) + J Δ = g·T + o, so the least-squares
        # solution of [J, T, 1] · x = patch(p) is x = [−Δ, g, o]
        du, dv, gain = -float(sol[0]), -float(sol[1]), float(sol[2])
        resid = r - jac @ sol
        u += du
        v += dv
        if math.hypot(u - u0, v - v0) > max_shift:
            return None
        if math.hypot(du, dv) < tol:
            floor = _SCALE_FLOOR * contrast * abs(gain)
            abs_r = np.abs(resid[inside])
            # |z| > 1 needs |r| > C·scale ≥ C·floor: skip the median on a clean patch
            if robust and reweighted < _MAX_REWEIGHT and (abs_r > _TUKEY_C * floor).any():
                scale = max(1.4826 * float(np.median(abs_r)), floor)
                z = resid / (_TUKEY_C * scale)
                if (np.abs(z[inside]) > 1.0).any():
                    w = w_base * np.clip(1.0 - z * z, 0.0, None) ** 2
                    reweighted += 1
                    continue
            converged = True
            break
    # the last step moved the estimate after the last evaluation: carry the patch along to
    # first order, so the patch (score, template update) is aligned with the result
    patch = patch + d_du * du + d_dv * dv  # type: ignore[operator]
    n_eff = float(np.count_nonzero(w))
    s2 = float((w * resid * resid).sum()) / max(n_eff - 4.0, 1.0)
    # translation block of s2 · (JᵀWJ)⁻¹ = s2 · V diag(1/s²) Vᵀ
    cov_p = (vt[:, :2].T / s_vals**2) @ vt[:, :2] * s2
    sigma = math.sqrt(max(0.5 * (cov_p[0, 0] + cov_p[1, 1]), 0.0))
    score = weighted_ncc(patch, tpl, w_base.reshape(shape))
    inlier = np.divide(w, w_base, out=np.ones_like(w), where=inside).reshape(shape)
    return RefineResult(
        u=u,
        v=v,
        gain=gain,
        offset=float(sol[3]),
        sigma=sigma,
        score=score,
        iterations=it,
        converged=converged,
        patch=patch,
        inlier=inlier,
    )
