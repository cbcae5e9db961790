# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""The kernel subpackage's contracts: its boundary, the packed-block specs against what the
kernels read, the cache stamp and the CustomLaw re-binding set."""
import ast
import shutil
from pathlib import Path

import numpy as np
import pytest

import softarm_model as sm
from conftest import ROOT
from softarm_model._kernels import custom, entry, jit
from softarm_model._kernels import layout as kl
from softarm_model._kernels.compile import compile_arm, compile_loads

KERNELS = ROOT / 'softarm_model' / '_kernels'
PUBLIC = {'compile', 'entry', 'layout'}


def _py(f):
    return getattr(f, 'py_func', f)


def test_only_compile_entry_and_layout_are_imported_from_outside_the_kernels():
    seen, bad = set(), []
    sources = [p for d in ('softarm_model', 'softarm_ros') for p in (ROOT / d).rglob('*.py')
               if KERNELS not in p.parents]
    for path in sources:
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.ImportFrom):
                continue
            mod = node.module or ''
            names = [a.name for a in node.names]
            if mod.endswith('_kernels'):                 # from ._kernels import entry
                used = set(names)
            elif '_kernels.' in mod:                     # from ._kernels.entry import x
                used = {mod.split('_kernels.')[1].split('.')[0]}
            else:
                continue
            seen |= used
            if used - PUBLIC:
                bad.append(f'{path.relative_to(ROOT)}: {mod} {names}')
    assert not bad, bad
    assert seen == PUBLIC                  # the scan sees the imports it polices


def _scenes():
    planar, spatial = sm.load_arm('planar_30mm'), sm.load_arm('spatial_40mm')
    two = sm.load_arm('planar_two_segment')
    cables = sm.Loads(cables=(sm.Cable(0.4, (0.1, 0.0, 0.0)), sm.Cable(0.2, (0.0, 0.1, 0.2))),
                      gravity=(0.0, 0.0, -9.81), tip_moment=(0.01, 0.02, 0.03),
                      tip_force_local=(0.1, 0.0, 0.0))
    return [(planar, 18, False, sm.Loads()), (planar, 7, True, cables),
            (spatial, 18, True, cables), (two, 11, False, sm.Loads(tip_force=(0.3, 0, 0)))]


@pytest.mark.parametrize('case', range(4))
def test_every_block_round_trips_through_its_spec_and_the_kernels_read_it_so(case):
    """pack(unpack(block)) is the block, and the kernel's unpackers (``unpack_arm``,
    ``unpack_loads``, ``unpack_tangent``) return exactly the spec's views: a field moved in
    one place and not the other fails here (exact: no arithmetic)."""
    arm, steps, three_d, loads = _scenes()[case]
    ca = compile_arm(arm, steps, three_d)
    cl = compile_loads(ca, loads)
    n_seg, n_g, n_st, n_a, n_lc = (int(v) for v in ca.I[2:7])
    dims = kl.arm_dims(n_seg, n_g, n_st, n_a, n_lc)
    ints = kl.unpack(kl.INT_FIELDS, dims, ca.I)
    geo = kl.unpack(kl.GEOMETRY_FIELDS, dims, ca.G)
    assert (n_st, n_a) == (len(ca.h), ca.n_actuators)
    np.testing.assert_array_equal(ints['seg_st'], ca.seg_st)
    np.testing.assert_array_equal(geo['h'], ca.h)
    np.testing.assert_array_equal(kl.pack(kl.INT_FIELDS, dims, ints, np.int64), ca.I)
    np.testing.assert_array_equal(kl.pack(kl.GEOMETRY_FIELDS, dims, geo), ca.G)
    got = _py(entry.unpack_arm)(ca.I, ca.G)
    assert got._fields == kl.ArmIn._fields
    want = dict(ints, spatial=bool(ints['spatial']), lo=geo['bounds'][0],
                hi=geo['bounds'][1], dom_lo=geo['bounds'][2], dom_hi=geo['bounds'][3],
                **{k: v for k, v in geo.items() if k != 'bounds'})
    for name in kl.ArmIn._fields:
        np.testing.assert_array_equal(getattr(got, name), want[name], err_msg=name)
    ldims = {'st': n_st, 'cab': int(cl.LI[1])}
    li = kl.unpack(kl.LOAD_INT_FIELDS, ldims, cl.LI)
    lf = kl.unpack(kl.LOAD_FIELDS, ldims, cl.LF)
    np.testing.assert_array_equal(lf['fm'], cl.fm)
    np.testing.assert_array_equal(lf['cab_a'], cl.cab_a)
    np.testing.assert_array_equal(kl.pack(kl.LOAD_FIELDS, ldims, lf), cl.LF)
    got = _py(entry.unpack_loads)(cl.LI, cl.LF, n_st)
    assert got._fields == kl.LoadIn._fields
    for name, value in {**li, **lf}.items():
        np.testing.assert_array_equal(getattr(got, name), value, err_msg=name)
    # The tangent buffer: a packed tangent whose every float is its own index.
    tg = kl.tangent(5, 3, ca.n_nodes, n_g, 4, n_m=3, n_f=2)
    tg.buf[:] = np.arange(len(tg.buf))
    tdims = {'NY': kl.NY, 'NS': kl.NS, 'd': 5, 'g': n_g, 'n': ca.n_nodes, 'res': 4}
    views = kl.unpack(kl.TANGENT_FIELDS, tdims, tg.buf)
    got = _py(entry.unpack_tangent)(tg.header, tg.buf)
    for name in kl.TANGENT_ARRAYS:
        np.testing.assert_array_equal(getattr(got, name), views[name], err_msg=name)
        np.testing.assert_array_equal(getattr(tg, name), views[name], err_msg=name)
    assert (got.nd, got.n_u, got.n_in) == (5, 3, 5)


def test_the_output_spec_is_what_a_state_reads():
    arm = sm.load_arm('spatial_40mm')
    st = sm.solve(arm, {arm.channels[0]: 60e3}, sm.Loads(gravity=(0, 0, -9.81)))
    ca = compile_arm(arm, sm.DEFAULT_STEPS, True)
    f = kl.out_fields(ca.n_nodes, ca.n_actuators, len(arm.segments))
    assert [e[0] for e in f] == [e[0] for e in kl.OUT_FIELDS]
    assert f[-1][2] == ca.n_out
    assert st.backbone.shape == dict((e[0], e[3]) for e in f)['backbone']


def test_pack_refuses_a_block_that_does_not_fit_its_spec():
    dims = {'st': 2, 'cab': 1}
    good = dict(fa=np.zeros((2, 3)), fm=np.zeros((2, 3)), fb=np.zeros((2, 3)), qm=[0, 0, 0],
                qm_loc=[0, 0, 0], f_loc=[0, 0, 0], cab_t=[1.0], cab_a=[[0, 0, 1]])
    assert len(kl.pack(kl.LOAD_FIELDS, dims, good)) == 3 * 6 + 9 + 1 + 3
    with pytest.raises(ValueError, match='cab_a'):
        kl.pack(kl.LOAD_FIELDS, dims, dict(good, cab_a=[0, 0]))
    with pytest.raises(ValueError, match='spec'):
        kl.pack(kl.LOAD_FIELDS, dims, {k: v for k, v in good.items() if k != 'qm'})
    with pytest.raises(ValueError, match='spec needs'):
        kl.unpack(kl.LOAD_FIELDS, dims, np.zeros(5))


def test_the_cache_stamp_covers_every_kernel_file(tmp_path, monkeypatch):
    """numba checks a cache entry against its own file only; the stamp is the hash of the
    whole folder, so a change to any kernel file invalidates every kernel's entry."""
    copy = tmp_path / '_kernels'
    shutil.copytree(KERNELS, copy, ignore=shutil.ignore_patterns('__pycache__'))
    stamps = []
    for edit in (None, 'law.py', 'layout.py', 'newton.py'):
        if edit:
            path = copy / edit
            path.write_text(path.read_text() + '\n# edited\n')
        monkeypatch.setattr(jit, '_HERE', copy)
        monkeypatch.setattr(jit, '_STAMP', None)
        stamps.append(jit.kernel_stamp())
    assert len(set(stamps)) == 4
    monkeypatch.setattr(jit, '_HERE', KERNELS.resolve())
    monkeypatch.setattr(jit, '_STAMP', None)
    assert jit.kernel_stamp() == jit.kernel_stamp()


def test_the_installed_locator_stamps_kernel_entries_and_only_those():
    pytest.importorskip('numba')
    if not jit.JIT_ENABLED:
        pytest.skip('numba disabled (SOFTARM_NO_JIT)')
    from numba.core import caching
    impl = getattr(caching, 'CacheImpl', None) or caching._CacheImpl
    first = impl._locator_classes[0]
    loc = first.from_function(_py(entry.solve_packed), str(KERNELS / 'entry.py'))
    assert loc is not None and loc.get_source_stamp() == jit.kernel_stamp()
    assert Path(loc.get_cache_path()).resolve() == (KERNELS / '__pycache__').resolve()
    assert first.from_function(test_pack_refuses_a_block_that_does_not_fit_its_spec,
                               __file__) is None     # any other file: numba's own locators


def test_a_custom_law_rebinds_exactly_the_kernels_that_reach_the_law():
    """Derived from the code: every kernel that names ``law_eval`` is re-bound, and every
    kernel that calls one of those; the built-in laws and law-free helpers are not."""
    dep = custom.law_dependents()
    direct = {n for n, f in jit.REGISTRY.items()
              if 'law_eval' in f.__code__.co_names and n != 'law_eval'}
    assert direct and direct <= dep
    assert {'solve_packed', 'law_eval_right', 'section_solve', 'integrate',
            'integrate_free'} <= dep
    assert not {'law_eval', 'mckibben_eval', 'linear_eval', 'unit'} & dep
    for name in dep:                       # each reaches the law through a re-bound kernel
        callees = custom._names(jit.REGISTRY[name].__code__)
        assert 'law_eval' in callees or callees & dep, name


def test_a_numba_without_the_cache_internals_compiles_uncached_and_says_so():
    """Where this numba's cache classes differ, the package still imports: it compiles in
    every process (never a stale cache) and warns once."""
    import subprocess
    import sys
    pytest.importorskip('numba')
    code = ('import warnings, numba.core.caching as c\n'
            'for n in ("CacheImpl", "_CacheImpl"):\n'
            '    if hasattr(c, n): delattr(c, n)\n'
            'with warnings.catch_warnings(record=True) as w:\n'
            '    warnings.simplefilter("always")\n'
            '    from softarm_model._kernels import jit\n'
            'print(jit.JIT_ENABLED, jit.DISK_CACHE, any("not cached" in str(x.message) '
            'for x in w))')
    out = subprocess.run([sys.executable, '-c', code], capture_output=True, text=True,
                         timeout=120, cwd=ROOT)
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ['True', 'False', 'True']
