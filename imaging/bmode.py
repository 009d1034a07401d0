r"""The B-mode proxy: a ray-cast ultrasound image of the scene at a probe pose.

Along every scan line (:mod:`imaging.raycast`) the complex baseband echo at depth ``z`` is

.. math::

    s(z) = c_j \,\Big[b_{m(z)}\, \xi(\mathbf{p}(z)) + G\, r(z)\, g(\theta(z))\Big]\,
           e^{-2\int_0^z \alpha_{m}(f)\,dz'}\; \prod_{z_k < z} \big(1 - r_k^2\big) + n(z)

* ``m(z)``: the tissue at the sample; ``b_m`` its scatter strength and ``xi`` the world-fixed
  seeded scatterer field (:mod:`imaging.speckle`), hence coherent speckle;
* ``r = |Z_2 - Z_1| / (Z_2 + Z_1)``: the amplitude reflection coefficient where the tissue
  changes, ``G`` (:attr:`BModeSettings.specular_gain`) its gain against the speckle;
  ``g(theta) = (1 - kappa) exp(-(theta/theta_s)^2) + kappa cos(theta)``: a specular lobe plus a
  diffuse part, so echoes fall with the angle of incidence;
* round-trip attenuation, linear in frequency, integrated through the tissues along the line, and
  the round-trip transmission ``1 - r^2`` of every interface passed: behind bone (``r = 0.6``,
  5.5 dB/(cm MHz)) the signal is gone, the acoustic shadow; behind the bladder (nearly lossless)
  it is brighter than around it, the posterior enhancement;
* ``c_j``: the coupled fraction of the line's element (:mod:`imaging.contact`), 0 for a lost line;
* ``n``: seeded electronic noise.

The beam has an elevation thickness (:attr:`~imaging.transducer.Transducer.slice_thickness_m`):
every line is traced in :attr:`~imaging.transducer.Transducer.slice_planes` sub-planes across it,
and the speckle amplitude is the Gaussian-weighted RMS of the sub-planes' ``b_m x gain`` (partial
volume, incoherent), the interface echoes their weighted mean; the speckle pattern and the tissue
map (the target mask) are the centre plane's. A bone that the slice only grazes therefore casts a
partial shadow, and the score moves with the out-plane angle instead of jumping.

Then a Gaussian point-spread blur (OpenCV, axial and lateral sizes in metres), the envelope,
time-gain compensation for the nominal soft-tissue attenuation and log compression to
:attr:`BModeSettings.dynamic_range_db` (OpenCV), giving an image in ``[0, 1]``. Image arrays are
``n_samples x n_lines`` (rows: depth, columns: scan lines), before scan conversion.
"""

from __future__ import annotations

import math
import numbers
import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from imaging.anatomy import Anatomy, anatomy_for
from imaging.contact import DEFAULT_GAP_THRESHOLD_M, AcousticContact, acoustic_contact
from imaging.errors import ImagingConfigError
from imaging.pose import ProbePose
from imaging.raycast import LineTrace, LineTracer
from imaging.speckle import ScattererField
from imaging.tissues import get_tissue
from imaging.transducer import Transducer
from sim.checks import real


def envelope(iq: np.ndarray) -> np.ndarray:
    """The magnitude of I/Q samples, the same bits wherever they lie in memory.

    Not ``cv2.magnitude``: its SIMD path depends on where the arrays lie in memory, so the same
    image came out one ulp apart from run to run. Products, a sum and a square root are each
    correctly rounded, so every SIMD path gives the same bits.

    Args:
        iq: ``(..., 2)`` float32 samples, in-phase then quadrature on the last axis.

    Returns:
        ``(...)`` float32 envelope ``sqrt(I^2 + Q^2)``.
    """
    re, im = iq[..., 0], iq[..., 1]
    return np.sqrt(re * re + im * im)


@dataclass(frozen=True)
class BModeSettings:
    """Parameters of the image formation (model parameters, not measured).

    Attributes:
        specular_gain: gain ``G`` of interface echoes relative to the speckle.
        specular_lobe_deg: width ``theta_s`` of the specular lobe, degrees.
        diffuse_fraction: ``kappa``, the diffuse (Lambertian) share of an interface echo.
        psf_axial_m: Gaussian sigma of the pulse along the line, metres (2 cycles at 7.5 MHz).
        psf_lateral_m: Gaussian sigma of the beam across lines, metres.
        noise_rms: electronic noise, relative to the soft-tissue speckle amplitude.
        dynamic_range_db: displayed dynamic range, dB.
        reference_db: level shown as white, dB relative to the unit speckle amplitude.
        tgc_tissue: tissue whose attenuation the time-gain compensation undoes.
        gap_threshold_m: largest face-to-skin gap that still couples (:mod:`imaging.contact`).
    """

    specular_gain: float = 40.0
    specular_lobe_deg: float = 12.0
    diffuse_fraction: float = 0.35
    psf_axial_m: float = 0.17e-3
    psf_lateral_m: float = 0.25e-3
    noise_rms: float = 2e-3
    dynamic_range_db: float = 60.0
    reference_db: float = 25.0
    tgc_tissue: str = "soft_tissue"
    gap_threshold_m: float = DEFAULT_GAP_THRESHOLD_M

    def __post_init__(self) -> None:
        # Each field's range: its value is checked here, in one line naming it, not at the first
        # render (a NaN reference level failed there as "the image holds NaN", and an infinite one
        # rendered a black image that scored four times the normal's).
        for name, lo, hi, open_lo in _RANGES:
            # Stored as the float checked: a one-element array passes and would stay an array.
            object.__setattr__(self, name, real(name, getattr(self, name), lo, hi, lo_open=open_lo, error=ImagingConfigError))
        get_tissue(self.tgc_tissue)  # TissueError, naming the known tissues


def check_seed(seed) -> int:
    """``seed`` as an ``int``, if an integer (Python's or numpy's, not a bool) in ``[0, 2**63)``.

    Raises:
        ImagingConfigError: anything else (``None`` too: an unseeded image is not reproducible).
    """
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or not 0 <= int(seed) < 2**63:
        raise ImagingConfigError(f"seed must be an integer in [0, 2**63), got {seed!r}")
    return int(seed)


#: ``(field, lo, hi, lo excluded)`` of :class:`BModeSettings`: wide physical bounds.
_RANGES: tuple[tuple[str, float, float, bool], ...] = (
    ("specular_gain", 0.0, 1e4, False),  # up to 80 dB over the speckle
    ("specular_lobe_deg", 0.1, 90.0, False),
    ("diffuse_fraction", 0.0, 1.0, False),
    ("psf_axial_m", 0.0, 0.01, False),
    ("psf_lateral_m", 0.0, 0.01, False),
    ("noise_rms", 0.0, 10.0, False),
    ("dynamic_range_db", 0.0, 200.0, True),
    ("reference_db", -200.0, 200.0, False),
    ("gap_threshold_m", 0.0, 0.01, False),
)


@dataclass
class BModeImage:
    """One rendered image, scan-line space (``n_samples x n_lines``).

    Attributes:
        image: float32 log-compressed B-mode in ``[0, 1]``.
        envelope: float32 envelope after TGC (linear amplitude).
        medium: int8 tissue index of each sample (``Anatomy.tissues`` order).
        target: bool mask of samples inside the anatomy's target structure(s).
        contact: the per-element acoustic contact.
        pose: the probe pose.
        ms: wall time of the render, milliseconds.
    """

    image: np.ndarray
    envelope: np.ndarray
    medium: np.ndarray
    target: np.ndarray
    contact: AcousticContact
    pose: ProbePose
    ms: float = 0.0
    info: dict = field(default_factory=dict)

    @property
    def shape(self) -> tuple[int, int]:
        """``(n_samples, n_lines)``."""
        return tuple(self.image.shape)

    def to_uint8(self) -> np.ndarray:
        """The image as 8-bit grey (``n_samples x n_lines``)."""
        return cv2.convertScaleAbs(self.image, alpha=255.0)


class BModeRenderer:
    """Renders B-mode images of one scene through one transducer.

    The scene's anatomy, the ray engines and the scatterer field are built once; each
    :meth:`render` then costs a few milliseconds (``benchmarks/imaging_speed.py``).

    Args:
        scene: a :class:`sim.scenes.Scene`.
        transducer: the array and its settings.
        anatomy: the tissues under the skin (default: :func:`imaging.anatomy.anatomy_for`).
        settings: image-formation parameters.
        seed: seeds the scatterer field and the electronic noise (see :meth:`reset`).
    """

    def __init__(self, scene, transducer: Transducer, anatomy: Anatomy | None = None, settings: BModeSettings | None = None, seed: int = 0) -> None:
        self.seed = check_seed(seed)
        self.scene = scene
        self.transducer = transducer
        self.anatomy = anatomy if anatomy is not None else anatomy_for(scene)
        self.settings = settings or BModeSettings()
        self.tracer = LineTracer(scene, self.anatomy)
        self.field = ScattererField(seed)
        f = transducer.frequency_mhz
        tissues = self.anatomy.tissues
        self._z = np.array([t.impedance_mrayl for t in tissues], dtype=np.float32)
        self._alpha = np.array([t.attenuation_np_per_m(f) for t in tissues], dtype=np.float32)
        self._neg2alpha_dz = (-2.0 * self._alpha * transducer.depth_m / transducer.n_samples).astype(np.float32)
        self._b = np.array([t.scatter_strength for t in tissues], dtype=np.float32)
        self._rho = np.array([t.scatter_density for t in tissues], dtype=np.float32)
        self._target_ids = np.array([2 + k for k, s in enumerate(self.anatomy.structures) if s.target], dtype=np.int8)
        self._tgc_alpha = get_tissue(self.settings.tgc_tissue).attenuation_np_per_m(f)
        self._origins_p, self._dirs_p = transducer.lines()
        self._depths = transducer.sample_depths_m
        dz = transducer.depth_m / transducer.n_samples
        self._dz = dz
        if transducer.is_fan:  # line spacing at mid-depth of the fan
            r = float(transducer.probe.tip_radius_m) + transducer.depth_m / 2
            dx = r * math.radians(transducer.fan_deg) / transducer.n_lines
        else:
            dx = transducer.probe.face_length_m / transducer.n_lines
        self._sigma_px = (self.settings.psf_axial_m / dz, self.settings.psf_lateral_m / dx)
        self.reset(seed)

    def reset(self, seed: int | None = None) -> None:
        """Re-seed the electronic noise (default: the constructor's seed); the same seed and
        poses give the same images.

        Raises:
            ImagingConfigError: a seed that is not an integer in [0, 2**63).
        """
        self._rng = np.random.default_rng(self.seed if seed is None else check_seed(seed))

    def _line_model(self, trace) -> tuple[np.ndarray, np.ndarray]:
        """Round-trip gain (attenuation x transmission) and interface echoes of one traced plane.

        Returns:
            ``(gain, echo)``, both ``n_samples x n_lines`` float32.
        """
        st = self.settings
        m = trace.medium
        # Interfaces are few: the reflection coefficient, its lobe and the transmission loss are
        # computed where the tissue changes only.
        i, j = np.nonzero(m[1:] != m[:-1])
        i = i + 1
        z1, z2 = self._z[m[i - 1, j]], self._z[m[i, j]]
        r = np.abs(z2 - z1) / (z2 + z1)
        cos = trace.cos_incidence[i, j]
        theta = np.arccos(np.clip(cos, 0.0, 1.0))
        lobe = (1 - st.diffuse_fraction) * np.exp(-((theta / math.radians(st.specular_lobe_deg)) ** 2)) + st.diffuse_fraction * cos
        echo = np.zeros(m.shape, dtype=np.float32)
        echo[i, j] = st.specular_gain * r * lobe
        # Round-trip gain in log form: attenuation integrated along the line plus the log
        # transmission (1 - r^2) of every interface strictly before the sample.
        log_gain = np.cumsum(self._neg2alpha_dz[m], axis=0)
        log_t = np.zeros(m.shape, dtype=np.float32)
        log_t[i, j] = np.log1p(-(r * r))
        log_gain += np.cumsum(log_t, axis=0) - log_t
        return np.exp(log_gain), echo

    def render(self, pose: ProbePose) -> BModeImage:
        """The B-mode image at ``pose`` (world)."""
        t0 = time.perf_counter()
        st = self.settings
        contact = acoustic_contact(self.scene, self.transducer, pose, st.gap_threshold_m)
        coupled = contact.coupled_fraction.astype(np.float32)
        origins = pose.to_world(self._origins_p)
        dirs = pose.directions_to_world(self._dirs_p)
        y_axis = pose.rotation[:, 1]
        offsets = self.transducer.slice_offsets_m
        n_l = len(origins)
        shifted = (origins[None, :, :] + offsets[:, None, None] * y_axis).reshape(-1, 3)
        trace_all = self.tracer.trace(shifted, np.tile(dirs, (len(offsets), 1)), self._depths)
        gain, echo = self._line_model(trace_all)
        wts = self.transducer.slice_weights.astype(np.float32)[None, :, None]
        speckle_power = (((self._b[trace_all.medium] * gain) ** 2).reshape(-1, len(offsets), n_l) * wts).sum(axis=1)
        echoes = ((echo * gain).reshape(-1, len(offsets), n_l) * wts).sum(axis=1)
        c = int(np.argmin(np.abs(offsets)))
        centre = (c, LineTrace(
            medium=trace_all.medium[:, c * n_l : (c + 1) * n_l],
            cos_incidence=trace_all.cos_incidence[:, c * n_l : (c + 1) * n_l],
            skin_depth_m=trace_all.skin_depth_m[c * n_l : (c + 1) * n_l],
        ))
        trace = centre[1]
        m = trace.medium
        n_s, n_l = m.shape
        # Partial volume: speckle amplitude is the RMS over the slice's sub-planes (incoherent),
        # interface echoes their mean; the speckle pattern and the tissue map are the centre plane's.
        points = origins[None, :, :] + self._depths[:, None, None] * dirs[None, :, :]
        speck = self.field.sample(points, self._rho[m])
        sig = (np.sqrt(speckle_power) * speck + echoes) * coupled[None, :]
        noise = self._rng.standard_normal((n_s, n_l, 2)).astype(np.float32) * np.float32(st.noise_rms / math.sqrt(2.0))
        iq = sig.astype(np.complex64).view(np.float32).reshape(n_s, n_l, 2) + noise
        iq = cv2.GaussianBlur(iq, (0, 0), sigmaX=max(self._sigma_px[1], 1e-3), sigmaY=max(self._sigma_px[0], 1e-3))
        # The blur lowers the speckle's amplitude by sqrt(4 pi sx sy); undo that, so tissue speckle has unit RMS.
        iq *= np.float32(math.sqrt(4 * math.pi * max(self._sigma_px[0], 0.5) * max(self._sigma_px[1], 0.5)))
        env = envelope(iq)
        env *= np.exp(2.0 * self._tgc_alpha * self._depths).astype(np.float32)[:, None]
        # Log compression: 20 log10(env) mapped from [ref - DR, ref] dB to [0, 1].
        logenv = cv2.log(np.maximum(env, np.float32(1e-12)))
        db = logenv * np.float32(20.0 / math.log(10.0))
        img = np.clip((db - (st.reference_db - st.dynamic_range_db)) / st.dynamic_range_db, 0.0, 1.0).astype(np.float32)
        target = np.isin(m, self._target_ids) if len(self._target_ids) else np.zeros_like(m, dtype=bool)
        return BModeImage(
            image=img,
            envelope=env,
            medium=m,
            target=target,
            contact=contact,
            pose=pose,
            ms=(time.perf_counter() - t0) * 1e3,
            info={"skin_depth_m": trace.skin_depth_m},
        )
