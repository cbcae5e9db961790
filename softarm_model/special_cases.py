# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The paper's closed-form special cases (Section 3.3), as derived and checked here.

Structurally minimal unloaded segments carry no actuator force (Eqs. 16-18, 22-25): every
actuator sits at its free-contraction strain eps_FC(P).  The strains then fix stretch and
curvature through the linear kinematics of Eq. 7 (the solver's ``closed_form`` path,
``_kernels.newton.closed_form_sections``, does this for any minimal layout; the functions here are
the paper's printed special cases, as corrected, for checks and for designers).

Two printed relations needed correcting when re-derived (tests pin both):

* Eq. 27: the fraction is inverted.  For actuators 1, 2, 3 at 0, 120 and 240 deg with 1 and 3
  pressurized, ``theta_b = atan(sqrt(3) (e1 - e3) / (e1 + e3)) - pi/3`` (quadrant-safe here
  as ``atan2(sqrt(3) e3, e3 - 2 e1)``); the printed form gives 30 deg instead of -60 deg for
  equal pressures.
* After Eq. 28: the pressurized actuator's stretch is ``1 + eps_FC(P1)``, not ``1 - eps_FC``.

Eq. 21 is the *base-curve* curvature kappa_c (world curvature of the centre line); the
s-curvature and the neutral-axis curvature are both ``-eps_FC / (2 R)``.
"""
from __future__ import annotations

import math

import numpy as np

from .actuators import ActuatorLaw

__all__ = ['planar_two_actuator', 'spatial_three_actuator']


def planar_two_actuator(law: ActuatorLaw, pressure: float, half_width: float) -> dict:
    """Unloaded planar segment, actuators at x = +R (pressurized) and -R (Eqs. 19-21).

    Returns neutral-axis height ``h`` [m] (Eq. 19), stretch ``lambda_c`` (Eq. 20), base
    curvature ``kappa_c`` [1/m] (Eq. 21) and s-curvature ``kappa_s`` [1/m].
    """
    e = float(law.free_contraction_strain(pressure))
    r = float(half_width)
    return {'h': -r, 'lambda_c': 1.0 + e / 2.0, 'kappa_c': -e / ((2.0 + e) * r),
            'kappa_s': -e / (2.0 * r), 'eps_fc': e}


def spatial_three_actuator(law: ActuatorLaw, p1: float, p3: float, radius: float) -> dict:
    """Unloaded three-actuator spatial segment, actuators 1 and 3 pressurized (Eqs. 26-28).

    Actuators k = 1, 2, 3 at angles (k - 1) 120 deg on a circle of ``radius`` [m].  Returns
    the bend direction ``theta_b`` [rad] (corrected Eq. 27), neutral-axis height ``h`` (Eq.
    26), neutral-axis curvature ``kappa_na`` (Eq. 28), stretch and base curvature.
    """
    e1, e3 = (float(v) for v in law.free_contraction_strain(np.array([p1, p3])))
    r = float(radius)
    theta_b = math.atan2(math.sqrt(3.0) * e3, e3 - 2.0 * e1)
    if e1 == 0.0 and e3 == 0.0:
        theta_b = 0.0
    n = np.array([math.cos(theta_b), math.sin(theta_b)])
    ang = 2 * math.pi / 3 * np.arange(3)
    a = r * np.column_stack([np.cos(ang), np.sin(ang)])
    h = float(a[1] @ n)                                     # Eq. 26
    # Eq. 28 with actuator 1; by symmetry actuator 3 serves when P1 = 0.
    i, e = (0, e1) if abs(e1) >= abs(e3) else (2, e3)
    den = float(a[i] @ n - a[1] @ n)
    kappa_na = -e / den if den != 0.0 else 0.0
    # Eq. 7 at the unstrained actuator 2 (stretch 1): lambda_c = 1 + a2.n kappa_s.
    lam = 1.0 + h * kappa_na
    return {'theta_b': theta_b, 'h': h, 'kappa_na': kappa_na, 'kappa_s': kappa_na,
            'lambda_c': lam, 'kappa_c': kappa_na / lam, 'eps_fc': (e1, e3)}
