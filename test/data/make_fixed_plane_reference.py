# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Regenerate fixed_plane_release_0_1.json from release 0.1 (commit 70bdf44):

    git worktree add /tmp/rel01 70bdf44
    PYTHONPATH=/tmp/rel01 .venv/bin/python test/data/make_fixed_plane_reference.py \
        test/data/fixed_plane_release_0_1.json
"""
import json
import sys

import softarm_model as sm

G = (0.0, 0.0, -9.81)
cases = [
    ('spatial_40mm', {'a1': 80e3}, dict(tip_force=(0, 0, -0.29), gravity=G)),
    ('spatial_40mm', {'a1': 60e3, 'a5': 30e3}, dict(tip_force=(0, 0, -0.29), gravity=G)),
    ('spatial_40mm', {'a1': 90e3, 'a2': 45e3}, dict(gravity=G)),
    ('spatial_40mm', {'a1': 100e3, 'a2': 20e3}, dict(gravity=G)),
    ('spatial_40mm', {'a1': 80e3}, dict(tip_force=(0, 0.01, 0))),
    ('spatial_40mm', {'a3': 60e3}, dict(gravity=(-9.81, 0, 0))),
    ('spatial_40mm', {'a2': 70e3, 'a4': 20e3}, dict(tip_force=(0.05, -0.1, -0.1), gravity=G)),
]
out = []
for name, p, ld in cases:
    st = sm.solve(sm.load_arm(name), p, sm.Loads(**ld))
    out.append(dict(arm=name, pressures=p, loads={k: list(v) for k, v in ld.items()},
                    converged=bool(st.converged), tip=st.tip_position.tolist(),
                    plates=st.plate_positions.tolist(), theta_b=float(st.bend_angle[0]),
                    bend_plane_residual=float(st.validity.bend_plane_residual)))
json.dump(dict(source='softarm 0.1.0 (commit 70bdf44), sm.solve at the defaults',
               cases=out), open(sys.argv[1], 'w'), indent=1)
