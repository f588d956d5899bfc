"""Vertical vehicle–track dynamics of a wheel with a metal scale (the scale paper's model).

``simulate(case)`` runs one :class:`~simulator.params.Case` and returns a
:class:`~simulator.results.Result`. Pure numerics: no files but the ones a caller asks for,
no recordings, no database.
"""

from simulator.params import Case, paper_case

__all__ = ["Case", "paper_case"]
