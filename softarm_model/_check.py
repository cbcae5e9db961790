# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Strict argument checks shared by the public API: numbers are real numbers (never bools
or strings), vectors have exactly three finite components, and every message names the
parameter, its value and what is allowed."""
from __future__ import annotations

import math
import numbers

import numpy as np

from .errors import InputError

__all__ = ['real', 'integer', 'vec3', 'name', 'as_float']


def _is_real(value) -> bool:
    return (isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_)))


def as_float(value) -> float:
    """``float(value)``, with integers too large for a float as +-inf (which every finite
    check then refuses with a typed error, instead of an OverflowError)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


def real(value, what: str, *, lo: float = -math.inf, hi: float = math.inf,
         lo_open: bool = False, unit: str = '') -> float:
    """``value`` as a finite float in [lo, hi] (``(lo, hi]`` with ``lo_open``)."""
    u = f' [{unit}]' if unit else ''
    if not _is_real(value):
        raise InputError(f'{what} must be a number{u}, got {value!r}')
    v = as_float(value)
    if not math.isfinite(v) or v > hi or v < lo or (lo_open and v == lo):
        left = '(' if lo_open else '['
        raise InputError(f'{what} must be finite and in {left}{lo:g}, {hi:g}]{u}, got {value!r}')
    return v


def integer(value, what: str, *, lo: int, hi: int) -> int:
    """``value`` as an int in [lo, hi] (Python or numpy integers only, never bools)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
        raise InputError(f'{what} must be an integer in [{lo}, {hi}], got {value!r}')
    if not lo <= int(value) <= hi:
        raise InputError(f'{what} must be an integer in [{lo}, {hi}], got {value!r}')
    return int(value)


def vec3(value, what: str, unit: str = '') -> tuple:
    """Exactly three finite real numbers (a sequence or array, not a string)."""
    u = f' [{unit}]' if unit else ''
    if isinstance(value, (str, bytes)) or not hasattr(value, '__len__'):
        raise InputError(f'{what} must be 3 numbers{u}, got {value!r}')
    items = list(np.asarray(value, dtype=object).reshape(-1)) if isinstance(
        value, np.ndarray) else list(value)
    if len(items) != 3 or not all(_is_real(x) for x in items):
        raise InputError(f'{what} must be 3 numbers{u}, got {value!r}')
    v = tuple(as_float(x) for x in items)
    if not all(math.isfinite(x) for x in v):
        raise InputError(f'{what} must be finite, got {v}')
    return v


def name(value, what: str) -> str:
    """A non-empty string (a channel or arm name); numbers and None are refused."""
    if not isinstance(value, str) or not value.strip():
        raise InputError(f'{what} must be a non-empty string, got {value!r}')
    return value
