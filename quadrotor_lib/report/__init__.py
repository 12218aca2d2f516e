"""The report's numbers and tables from what the notebooks compute: one call per notebook.

==============  =================================================================
``part1``       :func:`part1_outputs`: ``part1_macros.tex`` and the ablation table
``part2``       :func:`part2_outputs`: ``part2_macros.tex``
``bonus``       :func:`bonus_outputs`: ``bonus_macros.tex``
==============  =================================================================

Each writes into the figures folder the notebook writes to (:func:`~quadrotor_lib.viz.figures_dir`) and
returns the macros; the report ``\\input``\\ s them (``tools/report.py`` checks that every macro it uses is
defined).
"""

from .bonus import bonus_outputs
from .part1 import part1_outputs
from .part2 import part2_outputs

__all__ = ["part1_outputs", "part2_outputs", "bonus_outputs"]
