"""One `cpgwalk figures` run: the products the figures need, computed on the sweep engine,
and each figure's fig<key>.csv and fig<key>.png.

Products are computed at most once per run, level by level of their dependencies
(:meth:`Context.compute`); the items of all products of one level go to the cluster
together, so independent products run in parallel. Point results are cached by the sweep,
so a product another figure (or an earlier run) computed costs nothing. ``--quick``
(``ctx.quick``) asks every product for its coarse grid.

What the figures are and where each is computed: :mod:`walker_sim.paper.registry`.
"""

import csv
import os
import time
from typing import Dict, List, Optional, Sequence

from walker_sim.paper.registry import FIGURES, PRODUCTS
from walker_sim.sweep.engine import Sweep


class Context:
    """One `cpgwalk figures` run: the sweep, the settings, the products computed."""

    def __init__(self, sweep: Sweep, out_dir: str, quick: bool = False, log=None,
                 products: Optional[Dict] = None):
        self.sweep = sweep
        self.products = PRODUCTS if products is None else products
        self.out_dir = out_dir
        self.quick = quick
        self.data: Dict[str, dict] = {}
        self.seconds: Dict[str, float] = {}
        self.log = log or (lambda msg: None)

    def _wanted(self, names: Sequence[str]) -> List[str]:
        """The named products not computed yet and those they need, dependencies first."""
        want = []

        def add(name):
            if name in want or name in self.data:
                return
            if name not in self.products:
                raise KeyError('no product %r (known: %s)' % (name, ', '.join(self.products)))
            for dep in self.products[name].needs:
                add(dep)
            want.append(name)
        for n in names:
            add(n)
        return want

    def compute(self, names: Sequence[str]) -> None:
        """Compute the named products and what they need, level by level."""
        want = self._wanted(names)
        while want:
            level = [n for n in want if all(d in self.data for d in self.products[n].needs)]
            t0 = time.perf_counter()
            plans = []
            items = []
            for name in level:
                prod = self.products[name]
                inputs = {d: self.data[d] for d in prod.needs}
                its = list(prod.items(self, inputs))
                plans.append((name, inputs, len(items), len(its)))
                items += its
            self.log('computing %s (%d sweep items)' % (', '.join(level), len(items)))
            results = self.sweep.run(items, label=' + '.join(level)) if items else []
            for name, inputs, i0, n in plans:
                self.data[name] = self.products[name].finish(self, inputs, results[i0:i0 + n])
            dt = time.perf_counter() - t0
            for name in level:
                self.seconds[name] = dt
            self.log('  done in %.1f s (%s)' % (dt, ', '.join('%s %d' % kv for kv in
                                                        self.sweep.stats.items())))
            want = [n for n in want if n not in level]


def write_csv(path: str, columns: Sequence[str], rows: List[dict]) -> None:
    with open(path, 'w', newline='') as f:
        w = csv.DictWriter(f, fieldnames=list(columns), extrasaction='ignore')
        w.writeheader()
        for r in rows:
            w.writerow({c: ('' if r.get(c) is None else r.get(c)) for c in columns})


def parse_only(text: Optional[str], figures: Optional[Dict] = None) -> List[str]:
    """'3,4' -> ['3', '4'] (all registered figures for None); unknown keys raise."""
    figures = FIGURES if figures is None else figures
    if not text:
        return list(figures)
    keys = [k.strip() for k in text.split(',') if k.strip()]
    bad = [k for k in keys if k not in figures]
    if bad:
        raise ValueError('no figure %s; registered: %s' % (', '.join(bad), ', '.join(figures)))
    return keys


def make_figures(ctx: Context, keys: Sequence[str], figures: Optional[Dict] = None
                 ) -> List[str]:
    """Compute what the figures need, write fig<key>.csv and fig<key>.png; returns the
    files written. ``figures``: the registry (default the paper's)."""
    figures = FIGURES if figures is None else figures
    ctx.compute(sorted({p for k in keys for p in figures[k].needs}))
    files = []
    for k in keys:
        fig = figures[k]
        csv_path = os.path.join(ctx.out_dir, 'fig%s.csv' % k)
        write_csv(csv_path, fig.csv_columns, fig.rows(ctx))
        png = os.path.join(ctx.out_dir, 'fig%s.png' % k)
        fig.plot(ctx, png)
        files += [png, csv_path]
    return files
