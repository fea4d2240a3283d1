"""The design searches, one strategy per module behind one protocol (:mod:`.base`), and the
validated design spec (:mod:`.spec`).

- :class:`Alpha` K' = alpha K (:mod:`.alpha`);
- :class:`Area` the stable area over structured K (``kind = "structured"``; :mod:`.area`);
- :class:`Abscissa` the rightmost root at fixed delays (:mod:`.abscissa`);
- :class:`Joint` the gain and the scheduled delays together (:mod:`.joint`);
- :class:`Front` speed against tracking at a point (:mod:`.front`);
- :class:`Given` the gain in use, graded (``kind = "given"`` or ``"none"``; :mod:`.given`).

A robust design (:mod:`.robust`: :func:`parse_robust` builds the model and delay sets that
``DesignSpec(robust=...)`` takes) makes the abscissa and joint searches minimise the worst case.

Importing the package registers every built-in kind in :data:`SEARCHES`.
"""

from design.search.base import SEARCHES, Search, SearchContext, SearchOutcome, register
from design.search.alpha import Alpha
from design.search.area import Area
from design.search.abscissa import Abscissa
from design.search.joint import Joint
from design.search.front import Front
from design.search.given import Given
from design.search.robust import Robust, certify_robust, parse_robust
from design.search.spec import DesignSpec, parse_design

__all__ = [
    "SEARCHES",
    "Search",
    "SearchContext",
    "SearchOutcome",
    "register",
    "Alpha",
    "Area",
    "Abscissa",
    "Joint",
    "Front",
    "Given",
    "DesignSpec",
    "parse_design",
    "Robust",
    "certify_robust",
    "parse_robust",
]
