# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Command-line front ends of the model (argparse, printing, plots): :mod:`.design`
(``softarm-design``) and :mod:`.common`, the helpers every softarm CLI shares (one-line
errors and exit 2, output folders written atomically, strict number arguments).  The
library modules of :mod:`softarm_model` print nothing and import no matplotlib."""
