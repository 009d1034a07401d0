"""Contact properties of the scanned surface: compliance and friction.

Bullet models tissue compliance as a soft contact: a spring ``stiffness_n_per_m`` and a damper
``damping_n_s_per_m`` act along the contact normal (PyBullet's ``contactStiffness`` and
``contactDamping``), so the probe sinks a few millimetres at the scanning force.

Default friction: skin under ultrasound coupling gel, ``mu = 0.05``. We found no measurement of
probe-on-gelled-skin friction; the published skin values are for contacts without a lubricating
film: 0.46 +/- 0.15 on untreated skin (Zhang & Mak, Prosthet. Orthot. Int. 23:135, 1999), about
0.5 dry and above 1 moist (Derler & Gerhardt, Tribol. Lett. 45:1, 2012). A water-based gel film
keeps a sliding soft contact in the mixed/hydrodynamic branch of the Stribeck curve (Persson,
Kovalev & Gorb, Tribol. Lett. 50:17, 2013), where coefficients of a few hundredths are typical.
The value is a modelling assumption, and it matters: a probe that slides into contact along a
tilted axis ends with kinetic friction opposing the slide, so its lateral/axial force ratio is
``tan(theta - atan(mu) sign(theta))`` and force-only methods see a dead band of +/- atan(mu)
(2.9 deg at 0.05) around the normal. Every study therefore takes ``--friction``, and
``python -m studies.friction`` plots the behaviour for several values (the README's figure).

Default stiffness 2000 N/m. Bullet applies it at each contact point, so the indentation at 5 N
depends on how the probe bears (``python -m sim.measure --noise-n 0 --json``, ``penetration_mm``):
0.63 mm with the linear face flat (4 points), 1.26 mm on 2 points (an edge of the tilted face, or
the convex tip upright), about 2.5 mm on 1 point (the convex tip tilted out of plane): millimetres, the indentation of a light scanning touch. The damping,
40 N s/m, keeps the contact well damped for the probe's mass.

How rigid a contact may be: Bullet turns the spring and damper into the constraint's softness,
``1 / (h k + c)`` with ``h`` the time step, and a face resting on several points is statically
indeterminate once that softness vanishes, so the solver shares the load unevenly. The centre of
pressure of the linear face pressed flat on the planar phantom (``|torque| / f_z``, 5 N,
``python -m sim.measure --noise-n 0 --json --stiffness K --damping C``) follows ``h k + c``:
0.01 mm at the default 48 N s/m, 0.10 mm at 108, 0.35 at 208, 0.69 at 308, 0.99 at 408, then
16 mm at 4207 (``k = 1e6``) and 4008 (``c = 4000``), near the end of the 40 mm face, while
``|f_x| / f_z`` under a 10 deg tilt stays ``tan(theta)`` within 0.3 %. :func:`check_contact_rigidity` refuses ``h k + c`` above
:data:`MAX_CONTACT_RIGIDITY_N_S_PER_M`: at the 1/240 s step, 86 400 N/m at the default damping.
"""

from __future__ import annotations

from dataclasses import dataclass

from sim.checks import real
from sim.errors import ConfigError

DEFAULT_FRICTION = 0.05
DEFAULT_STIFFNESS_N_PER_M = 2000.0
DEFAULT_DAMPING_N_S_PER_M = 40.0
#: Largest ``time step x stiffness + damping`` a contact may have, N s/m: where the flat face's
#: centre of pressure drifts 1 mm off centre (module docstring).
MAX_CONTACT_RIGIDITY_N_S_PER_M = 400.0


#: The largest friction coefficient a contact takes (rubber on dry skin is about 1).
MAX_FRICTION = 2.0


@dataclass(frozen=True)
class TissueContact:
    """Friction and compliance of the surface.

    Attributes:
        friction: Coulomb coefficient between probe and skin (probe 1.0 x surface ``friction``,
            Bullet multiplies the two).
        stiffness_n_per_m: normal contact stiffness, N/m.
        damping_n_s_per_m: normal contact damping, N s/m.
    """

    friction: float = DEFAULT_FRICTION
    stiffness_n_per_m: float = DEFAULT_STIFFNESS_N_PER_M
    damping_n_s_per_m: float = DEFAULT_DAMPING_N_S_PER_M

    def __post_init__(self) -> None:
        for name in ("friction", "stiffness_n_per_m", "damping_n_s_per_m"):
            # A real number first (sim.checks): friction=True was mu = 1, "0.1" a TypeError.
            real(name, getattr(self, name))
        if not 0.0 <= self.friction <= MAX_FRICTION:
            raise ConfigError(f"friction must be in [0, {MAX_FRICTION:g}], got {self.friction}")
        if self.stiffness_n_per_m <= 0:
            raise ConfigError(f"contact stiffness must be > 0 N/m, got {self.stiffness_n_per_m}")
        if self.damping_n_s_per_m < 0:
            raise ConfigError(f"contact damping must be >= 0 N s/m, got {self.damping_n_s_per_m}")


def check_contact_rigidity(tissue: TissueContact, timestep_s: float) -> None:
    """Refuse a contact too rigid for Bullet to share a face's load (module docstring).

    Args:
        tissue: the surface's contact properties.
        timestep_s: the physics time step the contact is stepped at, seconds.

    Raises:
        ConfigError: ``timestep_s * stiffness + damping`` exceeds
            :data:`MAX_CONTACT_RIGIDITY_N_S_PER_M`, in one line naming both and the largest
            stiffness allowed at that damping.
    """
    rigidity = timestep_s * tissue.stiffness_n_per_m + tissue.damping_n_s_per_m
    if rigidity > MAX_CONTACT_RIGIDITY_N_S_PER_M:
        room = (MAX_CONTACT_RIGIDITY_N_S_PER_M - tissue.damping_n_s_per_m) / timestep_s
        allowed = (
            f"stiffness <= {room:.0f} N/m at damping {tissue.damping_n_s_per_m:g} N s/m"
            if room > 0
            else f"damping below {MAX_CONTACT_RIGIDITY_N_S_PER_M:g} N s/m"
        )
        shown = f"{rigidity:.0f}" if rigidity < 1e9 else f"{rigidity:.4g}"  # not 1e308 N/m's 306 digits
        raise ConfigError(
            f"contact stiffness {tissue.stiffness_n_per_m:g} N/m with damping {tissue.damping_n_s_per_m:g} N s/m is too rigid "
            f"for the engine to share the probe face's load: time step x stiffness + damping is {shown} N s/m, "
            f"allowed up to {MAX_CONTACT_RIGIDITY_N_S_PER_M:g} ({allowed})"
        )
