# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""What every softarm command line shares: one line and exit 2 on a softarm error, and an
output folder checked before the work starts."""
from __future__ import annotations

import sys
import tempfile
from pathlib import Path

from .errors import InputError, SoftarmError

__all__ = ['run', 'writable']


def run(prog: str, body, args) -> int:
    """``body(args)``; a :class:`SoftarmError` prints ``prog: error: ...`` and returns 2
    (with ``args.debug`` it propagates, traceback and all)."""
    try:
        return body(args)
    except SoftarmError as err:
        if getattr(args, 'debug', False):
            raise
        print(f'{prog}: error: {err}', file=sys.stderr)
        return 2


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
