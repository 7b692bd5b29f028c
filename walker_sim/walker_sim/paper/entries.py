"""The three kinds of entries of the paper's registry (:mod:`walker_sim.paper.registry`).

* A :class:`Product` is a named computation: ``items(ctx, inputs)`` returns the sweep
  items (:class:`~walker_sim.sweep.items.Task`, :class:`~walker_sim.sweep.items.Chain`)
  to run, ``finish(ctx, inputs, results)`` turns their results into the product's data
  (a dict); ``inputs`` holds the data of the products named in ``needs``. Products are
  computed at most once per run, level by level of their dependencies
  (:class:`walker_sim.paper.figures.Context`).
* A :class:`Figure` names its products, turns their data into CSV rows
  (``rows(ctx) -> list of dicts``, written with ``csv_columns``) and draws the PNG
  (``plot(ctx, path)``). The paper's stated values are marked in the plot.
* A :class:`Claim` is one quantitative statement of Sect. 3: what the paper says and its
  number (:mod:`walker_sim.paper.numbers`), the products ours comes from and the function
  that reads it from them (``ours(ctx) -> (value, note)``).

A figure module (``slope``, ``route_to_chaos``, ...) defines its entries as the tuples
``PRODUCTS``, ``FIGURES`` and ``CLAIMS``; the registry lists them.
"""

import dataclasses
from typing import Any, Callable, Optional, Sequence

from walker_sim.paper.numbers import Stated


@dataclasses.dataclass
class Product:
    name: str
    items: Callable            # (ctx, inputs) -> list of sweep items
    finish: Callable           # (ctx, inputs, results) -> dict
    needs: Sequence[str] = ()
    doc: str = ''


@dataclasses.dataclass
class Figure:
    key: str                   # '3'
    title: str
    needs: Sequence[str]       # products
    rows: Callable             # ctx -> list of dicts (the CSV)
    plot: Callable             # (ctx, path) -> None
    csv_columns: Sequence[str]
    doc: str = ''


@dataclasses.dataclass
class Claim:
    """One row of the claims table. ``digits``: half a unit of the paper's last stated
    digit, the only tolerance the paper implies (``agrees`` compares to it); ``pending``:
    why ours is not computed at all (then ours is null with that reason, so the table is
    complete)."""

    key: str
    where: str                 # 'Sect. 3.1, Fig. 3'
    text: str                  # the paper's statement
    paper: Any                 # its number (or True/False), None if it states none
    unit: str = ''
    needs: Sequence[str] = ()  # products
    ours: Optional[Callable] = None   # ctx -> (value, note)
    command: str = ''
    pending: str = ''          # why ours is not computed at all yet
    digits: Optional[float] = None    # half a unit of the paper's last stated digit
    quick_needs: Optional[Sequence[str]] = None   # the products under --quick, if fewer

    def needs_for(self, quick: bool) -> Sequence[str]:
        return self.needs if not quick or self.quick_needs is None else self.quick_needs


def claim_command(key: str) -> str:
    """The command that computes one claim alone."""
    return 'cpgwalk figures --claim %s' % key


def stated_claim(key: str, number: Stated, text: str, needs: Sequence[str],
                 ours: Callable, compare: bool = True, command: str = '', **kw) -> Claim:
    """A claim on one of the paper's stated numbers: where, value and unit from it, and
    (``compare``) ``agrees`` to half a unit of its last printed digit. The command
    defaults to :func:`claim_command`."""
    return Claim(key, number.where, text, number.value, number.unit, tuple(needs), ours,
                 command or claim_command(key), digits=number.half_unit if compare else None,
                 **kw)
