"""Gain synthesis: nominal designs, candidate searches, grading, CasADi refinement, what-if.

- :mod:`.spec` the validated ``[design]`` table (:class:`DesignSpec`);
- :mod:`.nominal` nominal gains for the delay-free plant (LQR, pole placement, LMI regions);
- :mod:`.search` the alpha and structured searches; :mod:`.refine` the CasADi refinement;
- :mod:`.grading` one candidate's grade (map, schedule, roots, twin, constraints);
- :mod:`.driver` a whole design (:func:`run_design`); :mod:`.whatif` one entry of K varied;
- :mod:`.results` the typed results (:class:`Grade`, :class:`DesignResult`,
  :class:`WhatIfResult`) and their statuses; plain data only through their ``to_dict()``.
"""

from .driver import run_design
from .grading import candidate_key, choose_best, grade
from .nominal import NominalDesign, nominal_design
from .results import DesignResult, DesignStatus, Grade, GradeStatus
from .whatif_results import WhatIfResult, WhatIfRow, WhatIfStatus
from .spec import DesignSpec, parse_design
from .whatif import parse_vary, whatif, whatif_grid

__all__ = [
    "run_design",
    "grade",
    "candidate_key",
    "choose_best",
    "NominalDesign",
    "nominal_design",
    "DesignSpec",
    "parse_design",
    "whatif",
    "whatif_grid",
    "parse_vary",
    "Grade",
    "GradeStatus",
    "DesignResult",
    "DesignStatus",
    "WhatIfResult",
    "WhatIfRow",
    "WhatIfStatus",
]
