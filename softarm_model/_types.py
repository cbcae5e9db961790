# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Type aliases of the public interface (SI units)."""
from __future__ import annotations

import os
from collections.abc import Mapping

from numpy.typing import ArrayLike

__all__ = ['ArrayLike', 'Pressures', 'PathLike']

#: Pressures [Pa]: a mapping channel -> Pa, or a sequence in ``arm.channels`` order.
Pressures = Mapping[str, float] | ArrayLike
#: A file path.
PathLike = str | os.PathLike
