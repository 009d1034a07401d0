r"""Ultrasound confidence maps by random walks (Karamalis et al. 2012).

A. Karamalis, W. Wein, T. Klein, N. Navab, "Ultrasound confidence maps using random walks",
Medical Image Analysis 16(6):1101-1112, 2012. Every pixel of the scan-line image
(``n_samples x n_lines``) is a node of an 8-connected graph. The confidence of a pixel is the
probability that a random walk started there reaches the transducer (the *sources*, top row,
value 1) before the end of the image (the *sinks*, bottom row, value 0). With the
attenuation-weighted intensity ``c_i = I_i exp(-alpha l_i)`` (``l`` the normalised depth) the edge
weights are

.. math::

    w_{ij} = \exp\!\big(-\beta\,(\,|c_i - c_j| / \max|c - c'| + \gamma_{ij})\big) + \epsilon,
    \qquad \gamma_{ij} = 0,\ \gamma,\ \sqrt 2\,\gamma \text{ (vertical, horizontal, diagonal)},

and the map solves the Dirichlet problem of the graph Laplacian, ``L_U x_U = -B^T x_M``, a
symmetric positive-definite sparse system (scipy). The paper's defaults are ``alpha = 2``,
``beta = 90``, ``gamma = 0.05``. ``epsilon = 1e-6`` keeps the graph connected (as in the authors'
MATLAB code). Following the paper, the attenuation weight is ``exp(-alpha l)`` (the MATLAB code
uses ``1 - exp(-alpha l)``).

One extension: ``sources`` gives the value of each top-row pixel, the coupled fraction of its
element (:mod:`imaging.contact`) in ``[0, 1]``. A scan line whose element is not in acoustic
contact sends nothing, so its top pixel is a sink (0), not a source: the confidence of a lost line
is low however uniform its (empty) column looks; a half-coupled element is a source of 0.5.

Solvers (:data:`SOLVERS`). With the unknowns in row-major order ``A`` is banded with half-bandwidth
``n_lines + 1``. ``"banded"`` (the default) factors it by LAPACK's banded Cholesky
(``scipy.linalg.solveh_banded``); ``"superlu_mmd"`` is scipy's SuperLU with the minimum-degree
ordering of ``A + A^T``; ``"spsolve"`` is plain ``scipy.sparse.linalg.spsolve`` (its default
COLAMD ordering): the baseline; ``"amg"`` is conjugate gradients preconditioned by a pyamg
smoothed-aggregation hierarchy (evolution strength) and ``"cg"`` unpreconditioned CG. On these
speckled images the edge weights span six decades (``exp(-beta d)`` against the ``epsilon``
floor); pyamg's setup alone costs more than a direct solve and a hierarchy reused from another
pose does not converge, so the direct banded factorisation is the default
(``benchmarks/imaging_speed.py`` measures them side by side).

Two options around the solve: ``smooth_px`` blurs the image (OpenCV Gaussian, sigma in pixels)
before the weights are taken, and ``downsample`` solves on the image shrunk by an integer factor
(OpenCV area averaging) and resizes the map back. The B-mode proxy's speckle grain is one to two
pixels, finer than on a scanner's display, so pixel-to-pixel speckle differences would otherwise
drive every weight to the ``epsilon`` floor; :data:`DEFAULT_SMOOTH_PX` brings the grain to a few
pixels.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import cv2
import numpy as np
import scipy.sparse as sp
from scipy.linalg import solveh_banded
from scipy.sparse.linalg import cg, spsolve

from imaging.errors import ImagingConfigError

SOLVERS = ("banded", "superlu_mmd", "spsolve", "amg", "cg")


@dataclass(frozen=True)
class ConfidenceResult:
    """A confidence map and how it was computed.

    Attributes:
        confidence: ``n_samples x n_lines`` float64 in ``[0, 1]``.
        solver: the solver used.
        iterations: iterations of an iterative solver (0 for the direct one).
        residual: relative residual ``||b - A x|| / ||b||`` of the solve.
        ms: wall time, milliseconds.
    """

    confidence: np.ndarray
    solver: str
    iterations: int
    residual: float
    ms: float


#: Default pre-smoothing of the image, Gaussian sigma in pixels (see the module docstring).
DEFAULT_SMOOTH_PX = 1.5
#: The widest pre-solve blur, pixels: wider than any image's side, where OpenCV's kernel of
#: about 6 sigma took seconds at 1e3 and did not finish at 1e6.
MAX_SMOOTH_PX = 100.0
#: The largest weight added to every edge: the intensity weights are in (0, 1], so at 1 the
#: edges already carry half their information; at 1e308 the system overflowed to NaN.
MAX_EPSILON = 1.0


class ConfidenceMap:
    """The random-walk confidence map of Karamalis et al. 2012.

    Args:
        alpha: attenuation coefficient of the depth weighting, ``>= 0``.
        beta: sensitivity of the edge weights to intensity differences, ``> 0``.
        gamma: penalty on horizontal (and ``sqrt 2`` times on diagonal) edges, ``>= 0``.
        solver: one of :data:`SOLVERS`.
        downsample: integer factor by which the image is shrunk before the solve, ``>= 1``.
        smooth_px: Gaussian sigma (pixels of the full image) of a blur before the solve, in
            ``[0, MAX_SMOOTH_PX]``.
        tol: relative residual of the iterative solvers.
        epsilon: weight added to every edge, in ``[0, MAX_EPSILON]``.

    Raises:
        ImagingConfigError: a parameter out of its range.
    """

    def __init__(self, alpha: float = 2.0, beta: float = 90.0, gamma: float = 0.05, solver: str = "banded", downsample: int = 1, smooth_px: float = DEFAULT_SMOOTH_PX, tol: float = 1e-6, epsilon: float = 1e-6) -> None:
        for name, v, lo in (("alpha", alpha, 0.0), ("gamma", gamma, 0.0), ("epsilon", epsilon, 0.0), ("smooth_px", smooth_px, 0.0)):
            if not (math.isfinite(v) and v >= lo):
                raise ImagingConfigError(f"confidence-map {name} must be a finite number >= {lo:g}, got {v}")
        for name, v, hi in (("epsilon", epsilon, MAX_EPSILON), ("smooth_px", smooth_px, MAX_SMOOTH_PX)):
            if v > hi:
                raise ImagingConfigError(f"confidence-map {name} must be at most {hi:g}, got {v:g}")
        if not (math.isfinite(beta) and beta > 0):
            raise ImagingConfigError(f"confidence-map beta must be a finite number > 0, got {beta}")
        if solver not in SOLVERS:
            raise ImagingConfigError(f"unknown confidence-map solver {solver!r}; allowed: {', '.join(SOLVERS)}")
        if not (isinstance(downsample, (int, np.integer)) and downsample >= 1):
            raise ImagingConfigError(f"downsample must be an integer >= 1, got {downsample!r}")
        if not (math.isfinite(tol) and 0 < tol < 1):
            raise ImagingConfigError(f"solver tolerance must be within (0, 1), got {tol}")
        self.alpha, self.beta, self.gamma, self.epsilon = float(alpha), float(beta), float(gamma), float(epsilon)
        self.solver, self.downsample, self.tol, self.smooth_px = solver, int(downsample), float(tol), float(smooth_px)

    # -- the system ----------------------------------------------------------------------------
    def system(self, image: np.ndarray, sources: np.ndarray | None = None) -> tuple[sp.csr_matrix, np.ndarray]:
        """The Dirichlet system ``A x = b`` over the unknown pixels (rows 1 .. n-2, row-major).

        Args:
            image: ``n_samples x n_lines`` intensities in ``[0, 1]`` (``n_samples >= 3``).
            sources: ``(n_lines,)`` value of each top-row pixel in ``[0, 1]`` (default: all 1).

        Returns:
            ``(A, b)``: the ``m x m`` SPD CSR matrix and ``(m,)`` right-hand side,
            ``m = (n_samples - 2) n_lines``.
        """
        img = np.asarray(image, dtype=np.float64)
        n_s, n_l = img.shape
        depth = np.linspace(0.0, 1.0, n_s)[:, None]
        c = img * np.exp(-self.alpha * depth)
        # Edge differences on the full grid: vertical (down), horizontal (right), diagonals.
        dv = np.abs(c[1:, :] - c[:-1, :])  # (n_s-1, n_l)
        dh = np.abs(c[:, 1:] - c[:, :-1])  # (n_s, n_l-1)
        dd1 = np.abs(c[1:, 1:] - c[:-1, :-1])  # down-right
        dd2 = np.abs(c[1:, :-1] - c[:-1, 1:])  # down-left
        scale = max(dv.max(initial=0.0), dh.max(initial=0.0), dd1.max(initial=0.0), dd2.max(initial=0.0))
        scale = 1.0 / scale if scale > 0 else 0.0
        b, eps = self.beta, self.epsilon
        wv = np.exp(-b * dv * scale) + eps
        wh = np.exp(-b * (dh * scale + self.gamma)) + eps
        g2 = math.sqrt(2.0) * self.gamma
        wd1 = np.exp(-b * (dd1 * scale + g2)) + eps
        wd2 = np.exp(-b * (dd2 * scale + g2)) + eps
        # Degree of every node (all its edges, to boundary nodes included).
        deg = np.zeros((n_s, n_l))
        deg[1:, :] += wv
        deg[:-1, :] += wv
        deg[:, 1:] += wh
        deg[:, :-1] += wh
        deg[1:, 1:] += wd1
        deg[:-1, :-1] += wd1
        deg[1:, :-1] += wd2
        deg[:-1, 1:] += wd2
        # Unknowns: rows 1 .. n_s-2. Banded matrix with offsets 0, 1, n_l, n_l+1, n_l-1 (and their transposes).
        m = (n_s - 2) * n_l
        main = deg[1:-1].ravel()
        right = np.zeros((n_s - 2, n_l))
        right[:, :-1] = wh[1:-1]  # (i, j) - (i, j+1); zero at the row end
        down = wv[1:-1].ravel()  # (i, j) - (i+1, j) within the unknowns: rows 1 .. n_s-3
        dr = np.zeros((n_s - 3, n_l))
        dl = np.zeros((n_s - 3, n_l))
        dr[:, :-1] = wd1[1:-1]  # (i, j) - (i+1, j+1); zero at the row end
        dl[:, 1:] = wd2[1:-1]  # (i, j) - (i+1, j-1); zero at the row start
        r = right.ravel()[: m - 1]
        drf = dr.ravel()[: max(m - n_l - 1, 0)]
        dlf = np.append(dl.ravel(), 0.0)[: max(m - n_l + 1, 0)]
        diagonals = [main, -r, -r, -down, -down, -drf, -drf, -dlf, -dlf]
        offsets = [0, 1, -1, n_l, -n_l, n_l + 1, -(n_l + 1), n_l - 1, -(n_l - 1)]
        keep = [k for k, d in enumerate(diagonals) if len(d)]
        A = sp.diags([diagonals[k] for k in keep], [offsets[k] for k in keep], shape=(m, m), format="csr")
        # Right-hand side: edges from the first unknown row to the top row (the sources).
        top = np.ones(n_l) if sources is None else np.asarray(sources, dtype=np.float64)
        rhs = np.zeros((n_s - 2, n_l))
        rhs[0] += wv[0] * top
        rhs[0, :-1] += wd2[0] * top[1:]  # (1, j) - (0, j+1): the down-left edge from (0, j+1)
        rhs[0, 1:] += wd1[0] * top[:-1]  # (1, j) - (0, j-1): the down-right edge from (0, j-1)
        return A, rhs.ravel()

    # -- solving -------------------------------------------------------------------------------
    def __call__(self, image: np.ndarray, sources: np.ndarray | None = None, x0: np.ndarray | None = None) -> ConfidenceResult:
        """The confidence map of ``image``.

        Args:
            image: ``n_samples x n_lines`` intensities in ``[0, 1]``.
            sources: ``(n_lines,)`` source value of each line's top pixel in ``[0, 1]``, e.g. the
                coupled fraction of its element, or bools (default: all 1).
            x0: optional ``n_samples x n_lines`` initial guess for the iterative solvers
                (e.g. the previous map in a BO loop).

        Raises:
            ImagingConfigError: an image that is not 2-D, has fewer than 3 rows or 3 lines
                (after downsampling), or holds non-finite values; an ``x0`` not of the image's
                shape or not finite.
        """
        t0 = time.perf_counter()
        img = np.asarray(image, dtype=np.float32)
        if img.ndim != 2 or min(img.shape) < 1:
            raise ImagingConfigError(f"confidence maps need a 2-D image (samples x lines), got shape {img.shape}")
        if x0 is not None:
            x0 = np.asarray(x0, dtype=np.float64)
            if x0.shape != img.shape or not np.all(np.isfinite(x0)):
                raise ImagingConfigError(f"x0 must be a finite initial map of the image's shape {img.shape}, got shape {x0.shape}" + ("" if x0.shape != img.shape else " with NaN or infinity"))
        if not np.all(np.isfinite(img)):
            raise ImagingConfigError("confidence maps need a finite image; it holds NaN or infinity")
        n_s, n_l = img.shape
        src = np.ones(n_l) if sources is None else np.asarray(sources, dtype=np.float64)
        if src.shape != (n_l,) or not np.all((src >= 0) & (src <= 1)):
            raise ImagingConfigError(f"sources must be one value in [0, 1] per line ({n_l}), got shape {src.shape}")
        if self.smooth_px > 0:
            img = cv2.GaussianBlur(img, (0, 0), self.smooth_px)
        k = self.downsample
        small_shape = (max(n_s // k, 1), max(n_l // k, 1))
        if small_shape[0] < 3 or small_shape[1] < 3:
            # The banded system couples each pixel to its neighbours in 3 columns.
            raise ImagingConfigError(
                f"confidence maps need at least 3 rows and 3 lines after downsampling by {k}, got "
                f"{small_shape[0]} x {small_shape[1]} (from {n_s} samples x {n_l} lines)"
            )
        if not src.any():  # nothing sends: no confidence anywhere
            return ConfidenceResult(np.zeros((n_s, n_l)), self.solver, 0, 0.0, (time.perf_counter() - t0) * 1e3)
        if k > 1:
            work = cv2.resize(img, (small_shape[1], small_shape[0]), interpolation=cv2.INTER_AREA)
            src_w = cv2.resize(src.astype(np.float32)[None, :], (small_shape[1], 1), interpolation=cv2.INTER_AREA)[0].astype(np.float64)
            guess = None if x0 is None else cv2.resize(np.asarray(x0, np.float32), (small_shape[1], small_shape[0]), interpolation=cv2.INTER_AREA)
        else:
            work, src_w, guess = img, src, x0
        A, b = self.system(work, src_w)
        x, iters = self._solve(A, b, None if guess is None else np.asarray(guess, dtype=np.float64)[1:-1].ravel(), work.shape[1])
        bn = float(np.linalg.norm(b))
        residual = float(np.linalg.norm(b - A @ x) / bn) if bn > 0 else 0.0
        conf = np.empty(work.shape)
        conf[0] = src_w
        conf[-1] = 0.0
        conf[1:-1] = np.clip(x, 0.0, 1.0).reshape(work.shape[0] - 2, work.shape[1])
        if k > 1:
            conf = cv2.resize(conf, (n_l, n_s), interpolation=cv2.INTER_LINEAR)
        return ConfidenceResult(conf, self.solver, iters, residual, (time.perf_counter() - t0) * 1e3)

    def _solve(self, A: sp.csr_matrix, b: np.ndarray, x0: np.ndarray | None, n_lines: int) -> tuple[np.ndarray, int]:
        if self.solver == "banded":
            return solveh_banded(_upper_bands(A, n_lines + 1), b, check_finite=False), 0
        if self.solver == "superlu_mmd":
            return spsolve(A.tocsc(), b, permc_spec="MMD_AT_PLUS_A"), 0
        if self.solver == "spsolve":
            return spsolve(A.tocsc(), b), 0
        count = [0]

        def tick(_):
            count[0] += 1

        if self.solver == "cg":
            x, _ = cg(A, b, x0=x0, rtol=self.tol, maxiter=20 * A.shape[0], callback=tick)
            return x, count[0]
        import pyamg

        ml = pyamg.smoothed_aggregation_solver(A, symmetry="symmetric", strength="evolution", max_coarse=300)
        residuals: list[float] = []
        x = ml.solve(b, x0=x0, tol=self.tol, accel="cg", maxiter=200, residuals=residuals)
        return x, max(len(residuals) - 1, 0)


def _upper_bands(A: sp.csr_matrix, k: int) -> np.ndarray:
    """``(k + 1) x m`` upper banded storage of the symmetric ``A`` (LAPACK ``ab``, ``uplo='U'``)."""
    m = A.shape[0]
    ab = np.zeros((k + 1, m))
    dia = A.todia()
    for off, data in zip(dia.offsets, dia.data):
        if 0 <= off <= k:
            ab[k - off, off:] = data[off:]
    return ab


def confidence_map(image: np.ndarray, sources: np.ndarray | None = None, **params) -> np.ndarray:
    """Shorthand: the ``n_samples x n_lines`` confidence map of ``image`` (see :class:`ConfidenceMap`)."""
    return ConfidenceMap(**params)(image, sources).confidence
