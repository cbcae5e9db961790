# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Batch solves: many pressure/load sets for one arm, warm-started along the sweep, spread
over processes (``concurrent.futures``) or a Dask cluster with the same call."""
from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from ._types import ArrayLike
from .design import Arm
from .errors import InputError
from .loads import Loads
from .statics import pressure_vector, solve

__all__ = ['BatchResult', 'batch_solve']


@dataclass(frozen=True)
class BatchResult:
    """Arrays over the N samples (NaN where ``converged`` is False)."""

    pressures: np.ndarray        # (N, n_channels) Pa
    tip_positions: np.ndarray    # (N, 3) m
    plate_positions: np.ndarray  # (N, n_plates, 3) m
    plate_poses: np.ndarray      # (N, n_plates, 7)
    converged: np.ndarray        # (N,) bool
    residuals: np.ndarray        # (N,) N
    methods: tuple               # (N,) path per sample
    status: np.ndarray           # (N,) Status values (int; Status(v) names one)
    messages: tuple              # (N,) 'converged' or the reason and where

    @property
    def n(self) -> int:
        """Number of samples."""
        return len(self.converged)

    @property
    def failures(self) -> tuple:
        """(N,) None where a sample converged, else its message.

        Deprecated: read :attr:`status` and :attr:`messages`; stays for one release."""
        return tuple(None if ok else m for ok, m in zip(self.converged, self.messages))


def _solve_chunk(args):
    arm, pressures, loads, warm, kw = args
    out, prev = [], None
    for p, ld in zip(pressures, loads):
        st = solve(arm, p, ld, start=prev if warm else None, **kw)
        out.append((st.tip_position, st.plate_positions, st.plate_poses, st.converged,
                    st.residual, st.method, int(st.status), st.message))
        if st.converged:
            prev = st
    return out


def batch_solve(arm: Arm, pressures: ArrayLike, loads: Loads | Sequence[Loads] | None = None, *,
                warm: bool = True, processes: int | None = 1, backend: str = 'process',
                client: Any = None, chunks: int | None = None,
                progress: Callable[[int], None] | None = None, **solve_kwargs) -> BatchResult:
    """Solve every row of ``pressures`` [Pa] (N, n_channels) under ``loads``.

    ``loads``: one :class:`Loads` for all rows or a sequence of N.  ``warm``: each row
    starts from the previous converged row of its chunk (keep sweeps ordered).
    ``processes``: worker processes (None: all cores; 1: in this process).
    ``backend='dask'`` sends the chunks to ``client`` (a ``distributed.Client``).
    ``progress(k)`` is called with the number of rows finished.  Extra keywords go to
    :func:`solve`.
    """
    p = np.atleast_2d(np.asarray(pressures, float))
    rows = [pressure_vector(arm, r) for r in p]
    n = len(rows)
    if loads is None or isinstance(loads, Loads):
        lds = [loads] * n
    else:
        lds = list(loads)
        if len(lds) != n:
            raise InputError(f'got {n} pressure rows but {len(lds)} load cases')
    workers = (os.cpu_count() or 1) if processes is None else int(processes)
    if backend not in ('process', 'dask'):
        raise InputError(f"backend={backend!r}; allowed: ['process', 'dask']")
    if backend == 'dask' and client is None:
        raise InputError("backend='dask' needs client= (a distributed.Client)")
    k = chunks or (1 if workers == 1 and backend == 'process' else max(workers * 4, 1))
    bounds = np.linspace(0, n, min(k, max(n, 1)) + 1).astype(int)
    parts = [(arm, rows[a:b], lds[a:b], warm, solve_kwargs)
             for a, b in zip(bounds, bounds[1:]) if b > a]
    results = []
    if backend == 'dask':
        futures = client.map(_solve_chunk, parts, pure=False)
        for f in futures:
            results.append(f.result())
            if progress:
                progress(sum(len(r) for r in results))
    elif workers == 1:
        for part in parts:
            results.append(_solve_chunk(part))
            if progress:
                progress(sum(len(r) for r in results))
    else:
        with ProcessPoolExecutor(workers) as pool:
            for r in pool.map(_solve_chunk, parts):
                results.append(r)
                if progress:
                    progress(sum(len(x) for x in results))
    flat = [x for r in results for x in r]
    return BatchResult(
        pressures=np.asarray(rows), tip_positions=np.array([x[0] for x in flat]).reshape(n, 3),
        plate_positions=np.array([x[1] for x in flat]).reshape(n, arm.n_plates, 3),
        plate_poses=np.array([x[2] for x in flat]).reshape(n, arm.n_plates, 7),
        converged=np.array([x[3] for x in flat], bool), residuals=np.array([x[4] for x in flat]),
        methods=tuple(x[5] for x in flat), status=np.array([x[6] for x in flat], np.int64),
        messages=tuple(x[7] for x in flat))
