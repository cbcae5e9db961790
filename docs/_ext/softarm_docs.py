# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Pages generated from the code at build time: the node's parameter table, from
``softarm_ros.parameters.SPECS`` (the table the node declares its parameters from)."""
from docutils import nodes
from docutils.parsers.rst import Directive


def _range(spec) -> str:
    if spec.choices:
        return ', '.join(str(c) for c in spec.choices)
    if spec.low is not None or spec.high is not None:
        lo = '' if spec.low is None else f'{spec.low:g}'
        hi = '' if spec.high is None else f'{spec.high:g}'
        return f'[{lo}, {hi}]'
    return ''


def parameter_rows():
    """(name, default, allowed, read-only, description) of every node parameter."""
    from softarm_ros.parameters import SPECS
    return [(s.name, repr(s.default), _range(s), 'yes' if s.read_only else '', s.description)
            for s in SPECS]


class ParameterTable(Directive):
    """``.. softarm-parameters::`` — the estimator node's parameters as a table."""

    def run(self):
        head = ('parameter', 'default', 'allowed', 'read-only', 'description')
        table = nodes.table()
        group = nodes.tgroup(cols=len(head))
        table += group
        for width in (18, 12, 14, 6, 50):
            group += nodes.colspec(colwidth=width)

        def row(cells):
            r = nodes.row()
            for c in cells:
                entry = nodes.entry()
                entry += nodes.paragraph(text=str(c))
                r += entry
            return r
        thead = nodes.thead()
        thead += row(head)
        body = nodes.tbody()
        for cells in parameter_rows():
            body += row(cells)
        group += thead
        group += body
        return [table]


def setup(app):
    app.add_directive('softarm-parameters', ParameterTable)
    return {'version': '1', 'parallel_read_safe': True}
