"""The claims table of `cpgwalk figures`: each claim of Sect. 3 with our number.

Every row (the claims: :data:`walker_sim.paper.registry.CLAIMS`, each defined next to the
figure it belongs to) has a stable key, what the paper says and its value (None where it
gives none; :mod:`walker_sim.paper.numbers`), the unit, our number read from the run's
products with a note on how it was made, and the command that reproduces it alone.
``agrees`` compares with the paper to the digits it states (half a unit of its last
digit), the only tolerance the paper implies; the note says what else bounds ours. A row
whose products this run did not compute says which command computes it. Written as
claims.md and claims.json.
"""

import json
import math
from typing import Dict, List, Optional, Sequence

from walker_sim.json_util import json_default as _json_default
from walker_sim.paper.entries import claim_command
from walker_sim.paper.registry import CLAIMS


def claims_needs(keys: Sequence[str], quick: bool = False, table=None) -> List[str]:
    """The products the claims of ``keys`` need (under ``quick``); unknown keys raise.
    ``table``: the claims (default the paper's, ``registry.CLAIMS``)."""
    by_key = {c.key: c for c in (CLAIMS if table is None else table)}
    bad = [k for k in keys if k not in by_key]
    if bad:
        raise ValueError('no claim %s; known: %s' % (', '.join(bad), ', '.join(by_key)))
    return sorted({p for k in keys for p in by_key[k].needs_for(quick)})


def _number(x):
    return isinstance(x, (int, float)) and not isinstance(x, bool) and math.isfinite(x)


def evaluate(ctx, keys: Optional[Sequence[str]] = None, table=None) -> Dict[str, dict]:
    """The claims table: key -> row (paper, ours, difference, agrees, note, command)."""
    rows = {}
    for c in (CLAIMS if table is None else table):
        if keys is not None and c.key not in keys:
            continue
        row = {'key': c.key, 'where': c.where, 'claim': c.text, 'unit': c.unit,
               'paper': c.paper, 'ours': None, 'difference': None,
               'relative_difference': None, 'agrees': None,
               'paper_digits': c.digits, 'note': '',
               'command': c.command or claim_command(c.key)}
        if c.pending:
            row['note'] = c.pending
            row['command'] = ''
        elif not all(p in ctx.data for p in c.needs_for(ctx.quick)):
            missing = [p for p in c.needs_for(ctx.quick) if p not in ctx.data]
            row['note'] = ('not computed in this run (needs %s): run `%s`'
                           % (', '.join(missing), c.command or claim_command(c.key)))
        else:
            try:
                ours, note = c.ours(ctx)
            except Exception as e:  # noqa: BLE001  (a claim never breaks the table)
                ours, note = None, 'error: %s: %s' % (type(e).__name__, e)
            row['ours'] = ours
            row['note'] = note
            if _number(ours) and _number(c.paper):
                row['difference'] = ours - c.paper
                if c.paper:
                    row['relative_difference'] = (ours - c.paper) / abs(c.paper)
                if c.digits is not None:
                    row['agrees'] = bool(abs(ours - c.paper) <= c.digits * (1 + 1e-9))
            elif isinstance(ours, bool) and isinstance(c.paper, bool):
                row['agrees'] = ours == c.paper
        rows[c.key] = row
    return rows


def fmt_value(x):
    if x is None:
        return '-'
    if isinstance(x, bool):
        return 'true' if x else 'false'
    if isinstance(x, float):
        return '%.6g' % x
    return str(x)


def to_markdown(rows: Dict[str, dict]) -> str:
    out = ['| key | where | claim | paper | ours | difference | agrees to the paper\'s '
           'digits | note | command |', '|---|---|---|---|---|---|---|---|---|']
    for r in rows.values():
        diff, rel = r['difference'], r['relative_difference']
        d = '-' if diff is None else '%+.3g' % diff
        if diff is not None and rel is not None:
            d += ' (%+.2f %%)' % (100 * rel)
        unit = (' ' + r['unit']) if r['unit'] and r['unit'] != '%' else r['unit']
        paper = fmt_value(r['paper']) + (unit if r['paper'] is not None else '')
        ours = fmt_value(r['ours']) + (unit if _number(r['ours']) else '')
        out.append('| %s | %s | %s | %s | %s | %s | %s | %s | %s |' % (
            r['key'], r['where'], r['claim'], paper, ours, d, fmt_value(r['agrees']),
            r['note'].replace('|', '/'), ('`%s`' % r['command']) if r['command'] else '-'))
    return '\n'.join(out) + '\n'


def write(rows: Dict[str, dict], md_path: str, json_path: str, meta: dict,
          title: str = 'Claims of Sect. 3: the paper against this model',
          command: str = 'cpgwalk figures') -> None:
    with open(md_path, 'w') as f:
        f.write('# %s\n\n' % title)
        f.write('Produced by `' + command + '` (%s). `difference` = ours - paper; `agrees` '
                'compares to half a unit of the paper\'s last stated digit.\n\n'
                % ', '.join('%s %s' % kv for kv in meta.items() if kv[0] in
                            ('quick', 'workers', 'wall_seconds')))
        f.write(to_markdown(rows))
    with open(json_path, 'w') as f:
        json.dump({'meta': meta, 'claims': rows}, f, indent=1, default=_json_default)
        f.write('\n')
