#!/usr/bin/env python3
# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""This tree against the previous release, side by side in one run.

The previous release (git tag ``0.2.0``, checked out as a git worktree in the temporary
directory) and this tree each time the same scenes in their own process, with
the same virtual environment, interleaved (old, new, old, new, ...; ``ROUNDS``) so that the shared
machine's drift hits both.  Per scene: median cold solve (inputs nudged by +-50 Pa), median
warm solve along a smooth pressure path (steps up to 84 Pa, as ``bench_solver``), the tip
error of the default settings against each version's own converged reference (240 steps,
tol 1e-12), and cold / warm; for this tree also the Python overhead
of an unloaded solve above its kernel.  Spatial scenes: release 0.1 solved them on the
fixed bend plane, this tree on the free one (each against its own reference).
Writes ``bench/out/release.{md,json}`` and the table of ``docs/performance.md``
(``docs/generated/release.md``).  Usage: ``python bench/bench_release.py``.
"""
from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / 'bench' / 'out'
TAG = '0.2.0'
RELEASE_COMMIT = '392d226'      # what 0.2.0 tags, for a clone without the tag
ROUNDS = 10                     # old, new, old, new, ...: the best of each is kept

PROBE = r'''
import json, math, sys, time
import numpy as np
sys.path.insert(0, sys.argv[1])
import softarm_model as sm
G = (0.0, 0.0, -9.81)
SCENES = {
    'planar_unloaded': ('planar_30mm', {'right': 80e3}, sm.Loads()),
    'table_tip_load': ('table:planar_30mm', {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0, 0))),
    'table_two_segment': ('table:planar_two_segment', {'base_right': 80e3, 'tip_right': 80e3},
                          sm.Loads(tip_force=(-0.88, 0, 0))),
    'planar_tip_load': ('planar_30mm', {'right': 80e3}, sm.Loads(tip_force=(-0.67, 0, 0))),
    'planar_cable': ('planar_30mm', {'right': 80e3},
                     sm.Loads(cables=(sm.Cable(0.67, (-0.30, 0.0, 0.235)),))),
    'two_segment_loaded': ('planar_two_segment', {'base_right': 80e3, 'tip_right': 80e3},
                           sm.Loads(tip_force=(-0.88, 0, 0))),
    'spatial_two_actuators': ('spatial_40mm', {'a1': 60e3, 'a5': 30e3},
                              sm.Loads(tip_force=(0, 0, -0.29), gravity=G)),
}
def med(f, n):
    ts = []
    for i in range(n):
        t0 = time.perf_counter(); f(i); ts.append(time.perf_counter() - t0)
    return float(np.median(ts))
out = {}
import dataclasses
for name, (arm_name, p, loads) in SCENES.items():
    # 'table:': the planar arm lying on its table as the paper tested it (planar: true).
    arm = sm.load_arm(arm_name.split(':')[-1])
    if arm_name.startswith('table:'):
        arm = dataclasses.replace(arm, planar_only=True)
    ref = sm.solve(arm, p, loads, steps=240, tol=1e-12)
    st = sm.solve(arm, p, loads)
    for _ in range(3):
        sm.solve(arm, p, loads)
    nudged = [{k: v + (50.0 if i % 2 else -50.0) * (v > 0) for k, v in p.items()}
              for i in range(2)]
    cold = med(lambda i: sm.solve(arm, nudged[i % 2], loads), 100)
    # Warm solves along a smooth path (bench_solver._along_path): steps up to 84 Pa.
    path = [{k: v + 2000.0 * math.sin(2 * math.pi * i / (150.0 + 37.0 * j)) * (v > 0)
             for j, (k, v) in enumerate(p.items())} for i in range(1001)]
    prev = [sm.solve(arm, path[0], loads)]
    evals = []
    def warm(i):
        prev[0] = sm.solve(arm, path[i + 1], loads, start=prev[0])
        evals.append(prev[0].evaluations)
    w = med(warm, 1000)
    out[name] = dict(cold_us=1e6 * cold, warm_us=1e6 * w, warm_evaluations=float(np.mean(evals)),
                     tip_error_m=float(np.linalg.norm(st.tip_position - ref.tip_position)),
                     converged=bool(st.converged),
                     stable=getattr(st, 'stable', None), snapped=bool(st.snapped))
    if name == 'planar_unloaded' and sys.argv[2] == 'new':
        from softarm_model import _paths
        from softarm_model._kernels.compile import compile_arm
        ca = compile_arm(arm, sm.DEFAULT_STEPS)
        pv = sm.pressure_vector(arm, p)
        buf = _paths._buffers(ca)
        kernel = med(lambda i: _paths._unloaded(ca, pv, buf, True), 300)
        out[name]['kernel_us'] = 1e6 * kernel
print(json.dumps(out))
'''


def _worktree() -> Path:
    import tempfile
    # Outside the source tree: the linters and the licence check scan bench/.
    tree = Path(tempfile.gettempdir()) / f'softarm-release-{TAG}'
    if not (tree / 'softarm_model').is_dir():
        has_tag = subprocess.run(['git', '-C', str(ROOT), 'rev-parse', '-q', '--verify',
                                  f'refs/tags/{TAG}'], capture_output=True).returncode == 0
        subprocess.run(['git', '-C', str(ROOT), 'worktree', 'add', '--detach', '--force',
                        str(tree), TAG if has_tag else RELEASE_COMMIT], check=True,
                       capture_output=True)
    return tree


def _probe(tree: Path, which: str) -> dict:
    res = subprocess.run([sys.executable, '-c', PROBE, str(tree), which], capture_output=True,
                         text=True, timeout=1800)
    if res.returncode:
        raise SystemExit(f'bench_release: {which} probe failed:\n{res.stderr}')
    return json.loads(res.stdout.strip().splitlines()[-1])


def main() -> int:
    old_tree = _worktree()
    runs = {'old': [], 'new': []}
    for _ in range(ROUNDS):                  # interleaved: drift hits both versions
        runs['old'].append(_probe(old_tree, 'old'))
        runs['new'].append(_probe(ROOT, 'new'))

    def best(which, scene, key):
        return min(r[scene][key] for r in runs[which])
    rows, md = {}, [f'# This tree vs release {TAG} (same run, same machine; best of {ROUNDS} '
                    'interleaved runs)', '',
                    '| scene | 0.2 cold µs | new cold µs | 0.2 warm µs | new warm µs | new warm '
                    '/ 0.2 | new cold/warm | 0.2 tip err | new tip err | new answer |',
                    '|---|---|---|---|---|---|---|---|---|---|']
    for scene in runs['new'][0]:
        r = {k: {w: best(w, scene, k) for w in runs} for k in ('cold_us', 'warm_us')}
        err = {w: runs[w][0][scene]['tip_error_m'] for w in runs}
        new = runs['new'][0][scene]
        rows[scene] = dict(cold_us=r['cold_us'], warm_us=r['warm_us'], tip_error_m=err,
                           warm_ratio=r['warm_us']['new'] / r['warm_us']['old'],
                           cold_over_warm_new=r['cold_us']['new'] / r['warm_us']['new'],
                           stable=new.get('stable'), snapped=new.get('snapped'))
        answer = ('snapped (the 0.2 answer is unstable)' if new.get('snapped')
                  else 'stable' if new.get('stable') else str(new.get('stable')))
        md.append(f"| {scene} | {r['cold_us']['old']:.0f} | {r['cold_us']['new']:.0f} | "
                  f"{r['warm_us']['old']:.0f} | {r['warm_us']['new']:.0f} | "
                  f"{rows[scene]['warm_ratio']:.2f} | "
                  f"{rows[scene]['cold_over_warm_new']:.2f} | {err['old']:.1e} | "
                  f"{err['new']:.1e} | {answer} |")
    un = runs['new'][0]['planar_unloaded']
    kernel = min(r['planar_unloaded']['kernel_us'] for r in runs['new'])
    overhead = best('new', 'planar_unloaded', 'cold_us') - kernel
    md += ['', f'Unloaded solve (closed form): {best("new", "planar_unloaded", "cold_us"):.1f} '
           f'µs, of which the kernel {kernel:.1f} µs: Python overhead {overhead:.1f} µs '
           f'(target <= 15 µs).']
    rows['unloaded_overhead_us'] = overhead
    rows['unloaded_kernel_us'] = kernel
    del un
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / 'release.json').write_text(json.dumps(rows, indent=1))
    (OUT / 'release.md').write_text('\n'.join(md) + '\n')
    import docs_page
    docs_page.write('release', 'bench_release.py', md[2:])
    print('\n'.join(md))
    return 0


if __name__ == '__main__':
    sys.exit(main())
