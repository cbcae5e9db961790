# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The front door: :func:`solve` an arm's equilibrium for pressures and loads.

``solve`` picks the cheapest exact path (Section 3.3): the closed form for structurally
minimal unloaded arms, constant curvature for any other unloaded arm, otherwise shooting
(see ``_kernels.integrate_plane``).  It raises :class:`InputError` only for invalid input;
a solve that finds no equilibrium returns a state with ``converged == False``, its
``status`` (:class:`~softarm_model.Status`) and a ``message``.

Branches: the answer is the stable equilibrium the arm reaches (``state.stability``;
``stability``).  A cold solve pressurizes, then follows the load from the unloaded shape;
``start=`` a previous state follows its branch (what the node and the replay do); where a
followed branch loses its stability the state snaps to the stable one it falls to
(``state.snaps``).  :func:`ramp` reproduces a loading protocol.  ``_strategy`` decides
the path.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
import sys
from collections.abc import Mapping, Sequence

import numpy as np

from ._check import as_float, integer
from ._kernels import layout as kl
from ._kernels.compile import CompiledArm, compile_arm
from ._paths import _buffers, _fixed_plane_twist, _unloaded
from ._strategy import PREDICTOR_STEP, secant, solve_loaded  # noqa: F401 (re-export)
from ._types import Pressures
from .design import BEND_PLANES, Arm
from .errors import InputError
from .loads import Loads
from .result import ArmState, Validity
from .stability import UNASSESSED, UNLOADED
from .status import Status

__all__ = ['solve', 'solve_sequence', 'ramp', 'pressure_vector', 'DEFAULT_STEPS',
           'DEFAULT_TOL', 'METHODS', 'TOL_RANGE', 'branch_distance']

DEFAULT_STEPS = 18          # RK4 steps per segment (rounded up to fill every plate interval)
DEFAULT_TOL = 1e-8          # scaled shooting residual [N] (tip moment / length, tip force)
DEFAULT_MAX_ITER = 40
METHODS = ('auto', 'closed_form', 'constant_curvature', 'shooting')
_NO_LOAD = Loads()
#: Margin on the tolerance bound of :func:`branch_distance` (the bound is first order; warm
#: and cold answers of one equilibrium measured at most 0.011 of the margined bound, median
#: 0.0006-0.009, on 80 random planar scenes at tol 1e-8..1e-4 N).
BRANCH_MARGIN = 10.0
#: Rounding floor of :func:`branch_distance` [m] (tips of one equilibrium from two Newton
#: paths at tol 1e-14 N agree to ~1e-13 m).
BRANCH_FLOOR = 1e-10
#: Tip compliance [m/N] assumed where the state's own is unavailable (an unpressurized
#: 30 mm planar arm: 0.02 m/N): generous, so that a tolerance gap is not read as two shapes.
FALLBACK_COMPLIANCE = 1.0
#: Allowed shooting tolerances [N].  Above 1e-4 N a solve can stop centimetres from the
#: equilibrium and still say converged; below 1e-14 N rounding cannot reach it.
TOL_RANGE = (1e-14, 1e-4)


def pressure_vector(arm: Arm, pressures: Pressures) -> np.ndarray:
    """Pressures [Pa] in ``arm.channels`` order from a mapping or a sequence; validated.

    Every value must be a real number (not a string, not a bool), finite and >= 0 (gauge).
    """
    fast = _fast_pressures(arm, pressures)
    if fast is not None:
        return fast
    if isinstance(pressures, Mapping):
        unknown = [k for k in pressures if k not in arm.channels]
        if unknown:
            raise InputError(f'unknown channel(s) {unknown}; arm {arm.name!r} has channels '
                             f'{list(arm.channels)}')
        values = [pressures.get(c, 0.0) for c in arm.channels]
        where = list(arm.channels)
    elif isinstance(pressures, np.ndarray) and pressures.dtype.kind in 'fiu':
        values, where = pressures.reshape(-1).tolist(), None
    elif isinstance(pressures, (list, tuple, np.ndarray)):
        values, where = list(np.asarray(pressures, dtype=object).reshape(-1)), None
    else:
        raise InputError(f'pressures must be a mapping channel -> Pa or a sequence of '
                         f'{len(arm.channels)} numbers in Pa, got {pressures!r}')
    for i, v in enumerate(values):
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Real):
            name = f'pressure of channel {where[i]!r}' if where else f'pressures[{i}]'
            raise InputError(f'{name} must be a number in Pa, got {v!r}')
    p = np.array([as_float(v) for v in values], dtype=float)
    if where is None and p.size != len(arm.channels):
        raise InputError(f'expected {len(arm.channels)} pressures (channels '
                         f'{list(arm.channels)}), got {p.size}')
    if not np.isfinite(p).all():
        raise InputError(f'pressures must be finite, got {p.tolist()} Pa')
    if not (p >= 0.0).all():
        raise InputError(f'pressures must be >= 0 Pa (gauge), got {p.tolist()} Pa')
    return p


_PLAIN = (float, int, np.float64)
_MAX_FLOAT = sys.float_info.max


def _fast_pressures(arm: Arm, pressures):
    """The common valid inputs (a float array of the right size, a dict of plain numbers)
    without the general checks; None where those must run (they also raise the errors)."""
    n = len(arm.channels)
    if type(pressures) is np.ndarray:
        if pressures.dtype == np.float64 and pressures.shape == (n,) and n:
            values = pressures.tolist()
            total = sum(values)                 # NaN or inf anywhere: not finite
            if min(values) >= 0.0 and total < math.inf and total == total:
                return pressures.copy()
        return None
    if type(pressures) is dict:
        chans = arm.__dict__.get('_channel_set')
        if chans is None:
            chans = arm.__dict__['_channel_set'] = frozenset(arm.channels)
        if len(pressures) > n or not chans.issuperset(pressures):
            return None
        values = [pressures.get(c, 0.0) for c in arm.channels]
        for v in values:
            if type(v) not in _PLAIN or not 0.0 <= v < math.inf or v > _MAX_FLOAT:
                return None             # (an int beyond float range: the general checks)
        return np.array(values, dtype=float)
    return None


def _checked(arm, pressures, loads, start, method, steps, tol, max_iter, bend_plane,
             continuation=True, check_branch=False, sensitivities=False):
    """Validate the arguments of :func:`solve`; returns (pressures [Pa], loads)."""
    if not isinstance(arm, Arm):
        raise InputError(f'arm must be an Arm (see load_arm), got {type(arm).__name__}')
    p = pressure_vector(arm, pressures)
    loads = _NO_LOAD if loads is None else loads
    if not isinstance(loads, Loads):
        raise InputError(f'loads must be a Loads, got {type(loads).__name__}')
    if (type(steps) is int and 1 <= steps <= 100000 and type(max_iter) is int
            and 1 <= max_iter <= 10000 and type(tol) is float
            and TOL_RANGE[0] <= tol <= TOL_RANGE[1] and method in METHODS
            and (bend_plane is None or bend_plane in BEND_PLANES)
            and (continuation is True or continuation is False)
            and (check_branch is True or check_branch is False)
            and (sensitivities is True or sensitivities is False)
            and (start is None or type(start) is ArmState)):
        return p, loads                         # the common case, checked in one pass
    if method not in METHODS:
        raise InputError(f'method={method!r}; allowed: {list(METHODS)}')
    if bend_plane is not None and bend_plane not in BEND_PLANES:
        raise InputError(f'bend_plane={bend_plane!r}; allowed: {list(BEND_PLANES)} or None '
                         '(the arm file\'s choice)')
    for name, value, hi in (('steps', steps, 100000), ('max_iter', max_iter, 10000)):
        if (isinstance(value, bool) or not isinstance(value, (int, np.integer))
                or not 1 <= value <= hi):
            raise InputError(f'{name} must be an integer in [1, {hi}], got {value!r}')
    if (isinstance(tol, (bool, np.bool_)) or not isinstance(tol, numbers.Real)
            or not TOL_RANGE[0] <= tol <= TOL_RANGE[1]):
        raise InputError(f'tol must be a number in [{TOL_RANGE[0]:g}, {TOL_RANGE[1]:g}] N '
                         f'(looser tolerances stop before the equilibrium), got {tol!r}')
    if not isinstance(continuation, (bool, np.bool_)):
        raise InputError(f'continuation must be True or False, got {continuation!r}')
    if not isinstance(check_branch, (bool, np.bool_)):
        raise InputError(f'check_branch must be True or False, got {check_branch!r}')
    if not (isinstance(sensitivities, (bool, np.bool_))
            or (isinstance(sensitivities, str) and sensitivities == 'pressures')):
        raise InputError(f"sensitivities must be True, False or 'pressures', got "
                         f"{sensitivities!r}")
    if start is not None and not isinstance(start, ArmState):
        raise InputError(f'start must be an ArmState, got {type(start).__name__}')
    return p, loads


def solve(arm: Arm, pressures: Pressures, loads: Loads | None = None, *,
          start: ArmState | None = None, method: str = 'auto', steps: int = DEFAULT_STEPS,
          tol: float = DEFAULT_TOL,
          max_iter: int = DEFAULT_MAX_ITER, continuation: bool = True,
          bend_plane: str | None = None, check_branch: bool = False,
          sensitivities: bool | str = False, allow_unstable: bool = False) -> ArmState:
    """Solve the equilibrium shape of ``arm`` at ``pressures`` under ``loads``.

    The answer is a stable equilibrium (``state.stable``; its ``stability_index`` is 0): a
    cold solve follows the load at the given pressures, a warm one the inputs from
    ``start``'s, and where the followed branch loses its stability the arm snaps to the
    stable state it falls to (``state.snapped``, ``state.snaps``).  Follower loads, a tip
    moment in 3-D and the fixed bend plane are not assessed (``stable`` None).

    Parameters
    ----------
    arm : Arm
        The design (:func:`load_arm`).
    pressures : mapping or array_like
        Gauge pressures [Pa]: channel -> Pa, or a sequence in ``arm.channels`` order.
    loads : Loads, optional
        External loads (SI units, base frame); None: none.
    start : ArmState, optional
        A previous state to warm-start from: the solve follows its branch.
    method : str
        One of :data:`METHODS` (``'auto'`` picks the cheapest exact path).
    steps : int
        RK4 steps per segment.
    tol : float
        Shooting tolerance [N], within :data:`TOL_RANGE`.
    max_iter : int
        Newton iterations at most per shooting run.
    continuation : bool
        Follow the load or input path where a direct step does not converge.
    bend_plane : {'free', 'fixed'}, optional
        Overrides ``arm.bend_plane`` for spatial arms.
    check_branch : bool
        After a converged warm solve, also solve cold and compare: ``state.branch`` is
        then ``'unique'`` or ``'multiple'`` (the cold path reaches another equilibrium,
        ``alternate_tip``, or none); else ``'unchecked'``.
    sensitivities : bool or 'pressures'
        Also compute the exact first derivatives of the shape in the pressures and the tip
        force (``state.tip_jacobian``, ``plate_jacobian``, ``tip_force_jacobian``, ...);
        ``'pressures'``: the pressure columns only (cheaper).
    allow_unstable : bool
        Return the equilibrium Newton finds nearest the cold guess or the start, stable or
        not (marked so).

    Returns
    -------
    ArmState
        The shape, with ``status`` (:class:`Status`) and ``message``; where no equilibrium
        was found ``converged`` is False and the arrays are NaN.

    Raises
    ------
    InputError
        For an invalid argument (a failed solve is a state, not an exception).
    """
    p, loads = _checked(arm, pressures, loads, start, method, steps, tol, max_iter, bend_plane,
                        continuation, check_branch, sensitivities)
    if not (allow_unstable is True or allow_unstable is False):
        if not isinstance(allow_unstable, (bool, np.bool_)):
            raise InputError(f'allow_unstable must be True or False, got {allow_unstable!r}')
        allow_unstable = bool(allow_unstable)
    state = _solve(arm, p, loads, start, method, int(steps), float(tol), max_iter,
                   continuation, bend_plane, check_branch, allow_unstable)
    if sensitivities and state.converged:
        from .sensitivity import sensitivities as _sens
        try:
            sens = _sens(arm, state, loads, steps=int(steps), tol=float(tol),
                         forces=not isinstance(sensitivities, str))
        except InputError as err:               # the fallback differences met a fold
            state = dataclasses.replace(state, warnings=state.warnings + (
                f'sensitivities unavailable: {err}',))
        else:
            state = state._replace(sensitivities=sens)
            if sens.unstable:
                state = state._replace(warnings=state.warnings + (
                    f'unstable equilibrium: the tip compliance has a negative eigenvalue '
                    f'({sens.tip_compliance_min:.3g} m/N), a small tip force moves the tip '
                    'against itself' + (' (out of the plane: the arm buckles sideways under '
                                        'this compression)' if state.bend_plane == 'planar'
                                        and sens.tip_force[1, 1] < 0 else ''),))
    return state


def _solve(arm, p, loads, start, method, steps, tol, max_iter, continuation, bend_plane,
           check_branch, allow_unstable=False) -> ArmState:
    ca = compile_arm(arm, int(steps))
    plane = 'planar' if arm.planar else (bend_plane or arm.bend_plane)
    unloaded = loads.is_unloaded(ca.mass)
    if method == 'auto':
        method = 'shooting' if not unloaded else (
            'closed_form' if ca.minimal else 'constant_curvature')
    if method in ('closed_form', 'constant_curvature'):
        if not unloaded:
            raise InputError(f'method={method!r} needs an unloaded arm; these loads act: {loads}')
        if method == 'closed_form' and not ca.minimal:
            raise InputError('method=closed_form needs a structurally minimal arm (2 actuator '
                             'columns planar, 3 actuators spatial)')
        out = _buffers(ca)
        st, node = _unloaded(ca, p, out, method == 'closed_form')
        return _state(ca, p, out, st, method, 0.0, 0, 1, None, None, 0.0, node, plane=plane,
                      loads=loads, stability=UNLOADED if st == kl.SH_CONVERGED else None)
    usable = (start is not None and start.converged and start.arm_name == arm.name
              and _usable_start(start, len(p)))
    sol = solve_loaded(arm, p, loads, start, int(steps), tol, max_iter, continuation, plane,
                       allow_unstable, usable)
    status = sol.status
    if status == kl.SH_CONVERGED and sol.plane == 'fixed':
        status = _fixed_plane_twist(sol.ca, sol.cl, sol.out, tol) or status
    converged = status == kl.SH_CONVERGED
    notes = [sol.note] if sol.note else []
    snapped = converged and bool(sol.snaps)
    if snapped and not sol.note:
        notes.append(_snap_note(sol.snaps))
    new_slope = None
    if (converged and sol.warm_kept and isinstance(start.loads, Loads)
            and (start.loads is loads or start.loads == loads)):
        new_slope = secant(start, p, sol.u)
    state = _state(sol.ca, p, sol.out, status, sol.method, sol.norm, sol.iterations,
                   sol.evaluations, sol.u, sol.jac, sol.cl.dropped, sol.node,
                   '; '.join(notes) or None, plane=sol.plane, start=sol.start,
                   snapped=snapped, loads=loads, slope=new_slope,
                   stability=sol.stability if converged else None,
                   snaps=sol.snaps if converged else ())
    if check_branch and sol.start == 'warm' and state.converged:
        cold = solve(arm, p, loads, method=method, steps=steps, tol=tol, max_iter=max_iter,
                     continuation=continuation, bend_plane=bend_plane,
                     allow_unstable=allow_unstable)
        alt = cold.tip_position if cold.converged else None
        multiple = alt is None or (
            float(np.linalg.norm(alt - state.tip_position)) > BRANCH_FLOOR
            and float(np.linalg.norm(alt - state.tip_position))
            > branch_distance(arm, state, loads, steps=steps, tol=tol))
        state = state._replace(branch='multiple' if multiple else 'unique',
                               alternate_tip=alt if multiple else None)
    return state


def branch_distance(arm: Arm, state: ArmState, loads: Loads, *, steps: int = DEFAULT_STEPS,
                    tol: float = DEFAULT_TOL) -> float:
    """How far apart [m] two answers of one equilibrium solved to ``tol`` [N] may lie.

    Every scaled residual component of a converged answer is at most ``tol``: an unbalanced
    tip force of up to sqrt(3) tol [N] and tip moment of up to sqrt(3) tol L [N m] (L the
    arm's length).  They move the tip by at most ``|C_F| sqrt(3) tol + |C_RF| sqrt(3) tol L``
    (``C_F`` the tip compliance [m/N], ``C_RF`` the tip rotation per tip force [rad/N],
    whose transpose is the tip displacement per tip moment by reciprocity; spectral
    norms; in-plane blocks for a state solved in its plane), for each of the two answers;
    :data:`BRANCH_MARGIN` times that, and never less than :data:`BRANCH_FLOOR`.  Warm and
    cold tips farther apart are two equilibria (``solve(..., check_branch=True)``).  The
    compliance is the state's own (computed when it carries no sensitivities);
    :data:`FALLBACK_COMPLIANCE` where it has none.
    """
    sens = state.sensitivities
    if sens is None or not sens.forces:
        from .sensitivity import sensitivities as _sens
        try:
            sens = _sens(arm, state, loads, steps=int(steps), tol=float(tol))
        except InputError:
            sens = None

    def _norm2(m) -> float:
        m = np.asarray(m, float)
        if m.size == 0 or np.isinf(m).any() or np.isnan(m).all():
            return FALLBACK_COMPLIANCE
        return float(np.linalg.norm(np.nan_to_num(m), 2))

    # A state solved in its plane has in-plane residuals only: the in-plane blocks.
    rows = ([0, 2], [1]) if state.bend_plane == 'planar' else ([0, 1, 2], [0, 1, 2])
    c_f = FALLBACK_COMPLIANCE if sens is None else _norm2(
        sens.tip_force[np.ix_(rows[0], rows[0])])
    c_rf = FALLBACK_COMPLIANCE if sens is None else _norm2(
        sens.tip_rotation_force[np.ix_(rows[1], rows[0])])
    per_answer = math.sqrt(3.0) * float(tol) * (c_f + c_rf * arm.length)
    return max(BRANCH_FLOOR, BRANCH_MARGIN * 2.0 * per_answer)


def _snap_note(snaps) -> str:
    """The warning a snapped state carries."""
    ev = snaps[-1]
    if ev.kind == 'lost':
        return 'branch lost: re-solved from the unloaded shape as a cold solve is'
    move = float(np.linalg.norm(np.asarray(ev.tip_after) - np.asarray(ev.tip_before)))
    return (f'snapped: the followed branch became unstable ({ev.kind}, {ev.mode}) at '
            f'{100 * ev.fraction:.1f} % of the {ev.path} path; the tip moved {1e3 * move:.1f} '
            'mm to a stable equilibrium' + (f' ({len(snaps)} snaps)' if len(snaps) > 1 else ''))


def _usable_start(start: ArmState, n_ch: int) -> bool:
    """The start state's shooting data are usable (arrays of consistent sizes: a state
    edited by hand with other ones is not used as a warm start)."""
    u, j, p = start.shooting_unknowns, start.jacobian, start.pressures
    return (isinstance(u, np.ndarray) and u.ndim == 1 and isinstance(j, np.ndarray)
            and j.shape == (len(u), len(u)) and isinstance(p, np.ndarray)
            and p.shape == (n_ch,))


def _state(ca: CompiledArm, p, out, status, method, norm, iters, nfev, u, jac, dropped, node,
           note=None, *, plane='planar', start='cold', snapped=False, loads=None, slope=None,
           stability=None, snaps=()):
    converged = status == kl.SH_CONVERGED
    message = 'converged'
    if not converged:
        reason = status if isinstance(status, str) else kl.SH_REASONS[status]
        where = f' at s = {ca.s[min(node, len(ca.s) - 1)]:.4f} m' if node >= 0 else ''
        message = reason + where
        out[0][:] = np.nan
        out[1][:] = -1
    index = ca.view_index
    warnings = (note,) if note else ()
    validity = _NO_VALIDITY                       # nothing to trust without an equilibrium
    if ca.spatial and ca.arm.planar:
        dropped = 0.0                             # solved in 3-D: nothing ignored
    if converged:
        a, b, _shape = index['stats']
        validity, warnings = _validity(ca.arm.law, p, out[0][a:b].tolist(), dropped, warnings)
    return ArmState._adopt({
        'converged': converged, 'method': method, 'residual': float(norm),
        'iterations': int(iters), 'evaluations': int(nfev),
        'status': Status.CONVERGED if converged else Status.of(message), 'message': message,
        'pressures': p, 's': ca.s, '_packed': (index, out[0], out[1]),
        'plate_index': ca.plate_index,
        'segment_nodes': ca.segment_nodes, 'validity': validity, 'warnings': warnings,
        'shooting_unknowns': None if u is None or not converged else u.copy(),
        'jacobian': None if jac is None or not converged else jac.copy(),
        'arm_name': ca.arm.name, 'bend_plane': plane,
        'start': start, 'snapped': snapped, 'branch': 'unchecked', 'alternate_tip': None,
        'sensitivities': None, 'loads': loads,
        'unknowns_slope': slope if converged else None,
        'stability': stability if converged and stability is not None else (
            UNASSESSED('no equilibrium') if not converged else UNASSESSED('not computed')),
        'snaps': tuple(snaps) if converged else ()})


def _validity(law, p, stats, dropped, warnings):
    """The converged state's :class:`Validity` and warnings (domain, p_max, dropped load)
    from the kernel's ``stats`` (min strain, max strain, strains outside, max bpr)."""
    n_out = int(stats[2])
    p_max = max(p.tolist(), default=0.0)
    p_high = p_max > law.p_max
    if n_out or p_high or dropped > 1e-12:
        warnings = list(warnings)
        if n_out:
            lo, hi = law.strain_domain
            warnings.append(f'{n_out} actuator strains outside the characterized domain '
                            f'[{lo}, {hi}] (min {stats[0]:.3f}, max {stats[1]:.3f})')
        if p_high:
            warnings.append(f'pressure above p_max={law.p_max:g} Pa: {p_max:g} Pa '
                            '(law extrapolated)')
        if dropped > 1e-12:
            warnings.append(f'planar arm: out-of-plane load components ignored (up to '
                            f'{dropped:.3g} N or N m)')
        warnings = tuple(warnings)
    return Validity._build(not (n_out or p_high), n_out + int(p_high), stats[1], stats[0],
                           stats[3], float(dropped)), warnings


_NO_VALIDITY = Validity(in_domain=False)


def solve_sequence(arm: Arm, pressures: Sequence, loads: Sequence | Loads | None = None,
                   **kwargs) -> list:
    """Solve a sequence of inputs, each warm-started from the previous converged state."""
    if isinstance(pressures, (str, bytes, Mapping)) or not isinstance(pressures, Sequence) \
            and not isinstance(pressures, np.ndarray):
        raise InputError(f'pressures must be a sequence of pressure sets (one per solve), got '
                         f'{pressures!r}')
    n = len(pressures)
    if loads is None or isinstance(loads, Loads):
        loads_seq = [loads] * n
    elif isinstance(loads, (list, tuple)):
        loads_seq = list(loads)
    else:
        raise InputError(f'loads must be a Loads, None or a sequence of Loads, got {loads!r}')
    if len(loads_seq) != n:
        raise InputError(f'got {n} pressure sets but {len(loads_seq)} load cases')
    out, prev = [], kwargs.pop('start', None)
    for p, ld in zip(pressures, loads_seq):
        st = solve(arm, p, ld, start=prev, **kwargs)
        out.append(st)
        prev = st if st.converged else prev
    return out


def ramp(arm: Arm, pressures: Pressures, loads: Loads, *, protocol: str = 'pressure_under_load',
         n: int = 20, **kwargs) -> ArmState:
    """Reach (pressures, loads) along a loading protocol and return the final state.

    ``protocol='pressure_under_load'`` applies the load at zero pressure, then raises the
    pressures (the validation experiments); ``'load_at_pressure'`` pressurizes unloaded,
    then raises the load (Fig. 11c).  ``n`` (>= 1) steps.  Where equilibria are multiple
    the two can differ.
    """
    if not isinstance(arm, Arm):
        raise InputError(f'arm must be an Arm (see load_arm), got {type(arm).__name__}')
    p = pressure_vector(arm, pressures)
    if not isinstance(loads, Loads):
        raise InputError(f'loads must be a Loads (sm.Loads() for none), got {loads!r}')
    n = integer(n, 'n (ramp steps)', lo=1, hi=100000)
    fr = np.linspace(0.0, 1.0, n + 1)
    if protocol == 'pressure_under_load':
        seq_p, seq_l = [p * f for f in fr], [loads] * len(fr)
    elif protocol == 'load_at_pressure':
        seq_p, seq_l = [p] * len(fr), [loads.scaled(f) for f in fr]
    else:
        raise InputError(f"protocol={protocol!r}; allowed: ['pressure_under_load', "
                         "'load_at_pressure']")
    return solve_sequence(arm, seq_p, seq_l, **kwargs)[-1]
