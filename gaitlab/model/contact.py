"""The ground contact model: what the simulator's contact spheres and passive toes are, and what every
planner assumes of them.

One object, :class:`ContactModel`, owned by :class:`gaitlab.sim.params.SimParams` (``SimParams.contact``)
and handed whole to the planners — the retarget's loaded feet, the walk's rolling feet, the
feed-forward — so that the planner's foot is the simulator's foot by construction, not by convention.
Its default numbers are written here and nowhere else (``tests/test_structure.py`` checks it).

- **Spheres** (8 per foot, three of them on the toe link; layout in :mod:`gaitlab.model.body`):
  each a spring of ``sphere_stiffness_n_m`` = 2e5 N/m (the thesis's 200 N/mm) and a damper of
  ``sphere_damping_n_s_m`` = 1e3 N·s/m, about half critical for a 5 kg foot on one sphere. The
  thesis's 2e4 (stiffness/10) is ten times overdamped and meets a landing foot with ``c v`` at once
  (2 kN at 0.1 m/s: the foot is thrown back, a 1.7 BW millisecond, then nothing); and the forefoot
  landing flat after a heel strike meets ``n c v`` over its spheres — measured on the embedded
  clip's foot-flat peaks: 3e3 → 1.73 BW, 2e3 → 1.53, 1e3 → 1.44 (the real walk: 1.39). 1e3 still
  loads a standing foot's spheres as the lever rule says (``tests/test_sim.py``).
- **Heel** (the spheres whose ``switch`` is "heel": the rear sphere of each foot, its own link on a fixed
  joint, as every sphere is): its own spring ``heel_stiffness_n_m`` and damper ``heel_damping_n_s_m``
  (None: the other spheres'), a person's heel pad and shoe instead of a 2e5 N/m sphere
  (docs/design.md, "A heel of its own"). The forefoot and toe keep the stiff spheres for push-off.
- **Friction**: PyBullet's single Coulomb coefficient, 0.9 (the thesis's kinetic 0.8 and its
  0.1 m/s threshold cannot be expressed).
- **Passive toe**: torque ``−k q − c q̇`` with k = 0.6 N·m/deg = 34.4 N·m/rad and
  c = 0.025 N·m·s/deg = 1.43 N·m·s/rad (thesis Table 2.4 read in Simscape's default units); the
  simulator makes the damping implicit (``c / (1 + c dt / I)``) for the toe's small inertia.
- **Gravity** ``gravity_m_s2`` (default :data:`gaitlab.constants.STANDARD_GRAVITY_M_S2`): the
  simulated world's, which the planners' loads and the analysis must use too.

Units: N/m, N·s/m, N·m/rad, N·m·s/rad, m/s².
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

from gaitlab.constants import STANDARD_GRAVITY_M_S2
from gaitlab.errors import InputError


@dataclass(frozen=True)
class ContactModel:
    """The ground contact shared by the simulator and every planner (module docstring)."""

    sphere_stiffness_n_m: float = 2.0e5
    sphere_damping_n_s_m: float = 1.0e3
    heel_stiffness_n_m: float | None = None
    heel_damping_n_s_m: float | None = None
    friction: float = 0.9
    toe_stiffness_nm_rad: float = 0.6 * 180.0 / math.pi
    toe_damping_nm_s_rad: float = 0.025 * 180.0 / math.pi
    gravity_m_s2: float = STANDARD_GRAVITY_M_S2

    def __post_init__(self) -> None:
        positive = ("sphere_stiffness_n_m", "sphere_damping_n_s_m", "heel_stiffness_n_m", "heel_damping_n_s_m",
                    "friction", "gravity_m_s2")
        for name, value in asdict(self).items():
            if value is None and name.startswith("heel_"):
                continue
            low_ok = value > 0 if name in positive else value >= 0
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or not low_ok:
                bound = "a positive number" if name in positive else "a number >= 0"
                none = " or None" if name.startswith("heel_") else ""
                raise InputError(f"contact model: {name} must be {bound}{none}, got {value!r}")

    @property
    def heel_k_n_m(self) -> float:
        """The heel sphere's stiffness, N/m (``heel_stiffness_n_m``, or the spheres' when None)."""
        return self.sphere_stiffness_n_m if self.heel_stiffness_n_m is None else float(self.heel_stiffness_n_m)

    @property
    def heel_c_n_s_m(self) -> float:
        """The heel sphere's damping, N·s/m (``heel_damping_n_s_m``, or the spheres' when None)."""
        return self.sphere_damping_n_s_m if self.heel_damping_n_s_m is None else float(self.heel_damping_n_s_m)

    def stiffness_n_m(self, heel: bool) -> float:
        """One sphere's stiffness, N/m: the heel's if ``heel``, else the others'."""
        return self.heel_k_n_m if heel else self.sphere_stiffness_n_m

    def damping_n_s_m(self, heel: bool) -> float:
        """One sphere's damping, N·s/m: the heel's if ``heel``, else the others'."""
        return self.heel_c_n_s_m if heel else self.sphere_damping_n_s_m

    def to_dict(self) -> dict:
        return asdict(self)


__all__ = ["ContactModel"]
