# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""What every softarm command line shares: one line and exit 2 on a softarm error, and an
output folder that is written whole or not at all."""
from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from pathlib import Path

from ..errors import InputError, SoftarmError

__all__ = ['run', 'writable', 'output_folder', 'add_force']


def run(prog: str, body, args) -> int:
    """``body(args)``; a :class:`SoftarmError` prints ``prog: error: ...`` and returns 2, or
    the error's ``exit_code`` (with ``args.debug`` it propagates, traceback and all)."""
    try:
        return body(args)
    except SoftarmError as err:
        if getattr(args, 'debug', False):
            raise
        print(f'{prog}: error: {err}', file=sys.stderr)
        return int(getattr(err, 'exit_code', 2))


def writable(folder: Path, what: str = 'output folder') -> Path:
    """Create ``folder`` and prove a file can be written there (fail before, not after)."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=folder):
            pass
    except OSError as err:
        raise InputError(f'cannot write the {what} {folder}: {err.strerror or err}') from err
    return folder


def add_force(ap) -> None:
    """The ``--force`` option of a command that writes an ``--out`` folder."""
    ap.add_argument('--force', action='store_true',
                    help='replace an existing --out folder (whole: nothing old is kept)')


@contextlib.contextmanager
def output_folder(folder: Path, force: bool = False, what: str = 'output folder',
                  inputs: tuple = ()):
    """Yield a fresh temporary folder beside ``folder``; on success it becomes ``folder``.

    An existing ``folder`` (a symbolic link included: the link is replaced, never its
    target) is refused (:class:`InputError`) unless ``force``, and then replaced whole.
    The current directory, a folder above it, and a folder holding one of ``inputs`` (the
    log a command reads) are always refused.  When the body raises, the temporary folder
    is removed and ``folder`` is left as it was: a failed run leaves nothing behind and
    never mixes old and new; so does a failure of the final renames (the old folder is put
    back).
    """
    import os
    folder = Path(folder)
    target = Path(os.path.abspath(folder))          # '..' resolved, links not followed
    if Path(os.path.abspath('.')).is_relative_to(target):
        raise InputError(f'the {what} {folder} is the current folder or one above it')
    for src in inputs:
        if Path(os.path.abspath(src)).is_relative_to(target):
            raise InputError(f'the {what} {folder} holds the input {src}')

    def present() -> bool:
        return folder.exists() or folder.is_symlink()
    if present() and not force:
        raise InputError(f'the {what} {folder} exists; give --force to replace it')
    if present() and not folder.is_symlink() and not folder.is_dir():
        raise InputError(f'the {what} {folder} is not a folder')
    parent = folder.parent if str(folder.parent) else Path('.')
    try:
        parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f'.{folder.name}.', suffix='.partial', dir=parent))
        umask = os.umask(0)
        os.umask(umask)
        tmp.chmod(0o777 & ~umask)                      # as a plain mkdir makes it
    except OSError as err:
        raise InputError(f'cannot write the {what} {folder}: {err.strerror or err}') from err
    try:
        yield tmp
        if present() and not force:
            raise InputError(f'the {what} {folder} appeared during the run; nothing written '
                             '(give --force to replace it)')
        old = None
        try:
            if present():
                old = Path(tempfile.mkdtemp(prefix=f'.{folder.name}.', suffix='.old',
                                            dir=parent))
                folder.rename(old / folder.name)
            tmp.rename(folder)
        except OSError as err:
            kept = old / folder.name if old is not None else None
            if kept is not None and (kept.exists() or kept.is_symlink()):
                try:
                    kept.rename(folder)                # put the old folder back
                except OSError:
                    raise InputError(f'cannot write the {what} {folder} '
                                     f'({err.strerror or err}); the previous one is in '
                                     f'{kept}') from err
            if old is not None:
                shutil.rmtree(old, ignore_errors=True)
            raise InputError(f'cannot write the {what} {folder}: {err.strerror or err}') \
                from err
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise


def json_safe(value):
    """``value`` with non-finite floats as None (strict JSON has no NaN or Infinity) and
    numpy scalars and arrays as plain Python."""
    import math

    import numpy as np
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.ndarray):
        return json_safe(value.tolist())
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    if isinstance(value, np.bool_):
        return bool(value)
    return value


def nonnegative(text: str) -> float:
    """argparse type: a finite number >= 0."""
    import argparse
    import math
    try:
        v = float(text)
    except ValueError:
        v = math.nan
    if not (math.isfinite(v) and v >= 0):
        raise argparse.ArgumentTypeError(f'must be a finite number >= 0, got {text!r}')
    return v


def int_in(lo: int, hi: int):
    """An argparse ``type``: an integer in [lo, hi], else a one-line usage error."""
    import argparse

    def parse(text):
        try:
            v = int(text)
        except ValueError:
            v = None
        if v is None or not lo <= v <= hi:
            raise argparse.ArgumentTypeError(f'must be an integer in [{lo}, {hi}], got {text!r}')
        return v
    return parse
