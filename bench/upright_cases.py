#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Stable answers, before and after: this tree against the previous release.

``planar_30mm`` upright under its own weight with in-plane tip loads (32 cases: left 0 or
5 kPa, right 20-80 kPa, f_x +-0.3 and +-0.67 N), and a 0.3 N side load swept twice round
the arm at (5, 80) kPa with ``start=`` the previous state (10 degree steps).  Each answer's
stability comes from the independent energy model of the tests (``test/energy_model.py``:
small elements, total potential energy, Hessian index).  Prints a markdown table and the
counts; writes ``bench/out/upright_cases.md``.  Usage: ``python bench/upright_cases.py``.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / 'test'), str(ROOT / 'bench')]

from bench_release import _worktree  # noqa: E402

import softarm_model as sm  # noqa: E402
from energy_model import check_state  # noqa: E402

PROBE = r'''
import json, math, sys
sys.path.insert(0, sys.argv[1])
import numpy as np, softarm_model as sm
G = (0.0, 0.0, -9.81)
arm = sm.load_arm('planar_30mm')
out = {'cases': [], 'sweep': []}
for left in (0.0, 5e3):
    for right in (20e3, 40e3, 60e3, 80e3):
        for fx in (-0.67, -0.3, 0.3, 0.67):
            st = sm.solve(arm, {'left': left, 'right': right},
                          sm.Loads(tip_force=(fx, 0, 0), gravity=G))
            out['cases'].append(dict(p=[left, right], fx=fx, conv=bool(st.converged),
                                     tip=st.tip_position.tolist() if st.converged else None,
                                     index=getattr(st, 'stability_index', None),
                                     snapped=bool(st.snapped)))
prev = None
for a in np.radians(np.arange(0.0, 721.0, 10.0)):
    loads = sm.Loads(tip_force=(0.3 * math.cos(a), 0.3 * math.sin(a), 0.0), gravity=G)
    st = sm.solve(arm, {'left': 5e3, 'right': 80e3}, loads, start=prev)
    out['sweep'].append(dict(a=float(math.degrees(a)), conv=bool(st.converged),
                             tip=st.tip_position.tolist() if st.converged else None,
                             snapped=bool(st.snapped),
                             index=getattr(st, 'stability_index', None)))
    prev = st if st.converged else prev
print(json.dumps(out))
'''
G = (0.0, 0.0, -9.81)


def _run(tree: Path) -> dict:
    r = subprocess.run([sys.executable, '-c', PROBE, str(tree)], capture_output=True,
                       text=True, timeout=1800)
    if r.returncode:
        raise SystemExit(f'upright_cases: probe of {tree} failed:\n{r.stderr}')
    return json.loads(r.stdout.strip().splitlines()[-1])


def _mm(t) -> str:
    return '({:.1f}, {:.1f}, {:.1f})'.format(*(1e3 * np.asarray(t))) if t else 'failed'


def _jumps(sweep) -> list:
    """Unflagged tip jumps > 30 mm between consecutive sweep states."""
    out = []
    for a, b in zip(sweep, sweep[1:]):
        if a['tip'] and b['tip'] and not b['snapped']:
            j = 1e3 * float(np.linalg.norm(np.subtract(b['tip'], a['tip'])))
            if j > 30:
                out.append((b['a'], round(j, 1)))
    return out


def main() -> int:
    old, new = _run(_worktree()), _run(ROOT)
    arm = sm.load_arm('planar_30mm')
    lines = ['| p_left kPa | p_right kPa | f_x N | 0.2 tip mm | 0.2 index (energy) | new tip mm '
             '| new index (ours / energy) | snapped | moved mm |',
             '|---|---|---|---|---|---|---|---|---|']
    unstable_old = unstable_new = 0
    for o, n in zip(old['cases'], new['cases']):
        loads = sm.Loads(tip_force=(o['fx'], 0, 0), gravity=G)
        # The 0.2 answer's energy index: at the equilibrium Newton finds from the cold
        # guess here (allow_unstable), when it is the 0.2 answer.
        d = sm.solve(arm, o['p'], loads, allow_unstable=True)
        eo = 'n/a (not reproduced)'
        if o['conv'] and d.converged and np.linalg.norm(d.tip_position - o['tip']) < 1e-5:
            eo = check_state(arm, d, loads)[0]
            unstable_old += eo != 0
        st = sm.solve(arm, o['p'], loads)
        en = check_state(arm, st, loads)[0]
        unstable_new += en != 0
        moved = (1e3 * float(np.linalg.norm(np.subtract(n['tip'], o['tip'])))
                 if o['tip'] and n['tip'] else float('nan'))
        lines.append(f"| {o['p'][0] / 1e3:.0f} | {o['p'][1] / 1e3:.0f} | {o['fx']:+.2f} | "
                     f"{_mm(o['tip'])} | {eo} | {_mm(n['tip'])} | {n['index']} / {en} | "
                     f"{n['snapped']} | {moved:.1f} |")
    lines.append(f'\nunstable answers (energy index > 0): 0.2 {unstable_old} of 32, '
                 f'new {unstable_new} of 32')
    for name, r in (('0.2', old), ('new', new)):
        sw = r['sweep']
        lines.append(f"side-load sweep {name}: {sum(s['conv'] for s in sw)}/{len(sw)} "
                     f"converged, unflagged jumps > 30 mm (angle, mm): {_jumps(sw)}, snaps "
                     f"flagged: {sum(s['snapped'] for s in sw)}, states with index > 0: "
                     f"{sum(1 for s in sw if s['index'])}")
    text = '\n'.join(lines)
    print(text)
    out = ROOT / 'bench' / 'out'
    out.mkdir(exist_ok=True)
    (out / 'upright_cases.md').write_text(text + '\n')
    return 0


if __name__ == '__main__':
    sys.exit(main())
