"""design: gain synthesis, delay scheduling, simulation and execution on top of :mod:`ctcr`.

Sub-packages, one step of the method each:

- :mod:`design.nominal` nominal gains for the delay-free plant (LQR, pole placement, LMI regions);
- :mod:`design.search` the searches (alpha, area, abscissa, joint, front, given), the design spec;
- :mod:`design.grading` a candidate's grade, its constraints and certification;
- :mod:`design.scheduling` stable regions and delay scheduling on the sample grid;
- :mod:`design.twin` the simulated rig (the cart-pendulum's nonlinear twin, the linear twin);
- :mod:`design.studies` what-if studies and the schedule-or-retune comparison;
- :mod:`design.execution` the only place that starts processes: the local pool or Dask, the store;
- :mod:`design.jobs` the paper's main job and the study of any problem (the report's input);
- :mod:`design.cli` the ``delaysched`` command line, one module per command.
"""

from design.engine import design, run_design
from design.grading.grader import grade
from design.grading.results import (
    Candidate,
    CandidateStatus,
    DesignResult,
    DesignStatus,
    StatusGroup,
)
from design.nominal.gains import nominal_design
from design.scheduling.schedule import Schedule, schedule_delays
from design.search import SEARCHES, Abscissa, Alpha, Area, Front, Given, Joint
from design.search.spec import DesignSpec, parse_design
from design.studies.whatif import whatif
from design.studies.whatif_results import WhatIfResult, WhatIfRow, WhatIfStatus

__all__ = [
    "design",
    "run_design",
    "Alpha",
    "Area",
    "Abscissa",
    "Joint",
    "Front",
    "Given",
    "SEARCHES",
    "DesignSpec",
    "parse_design",
    "Candidate",
    "CandidateStatus",
    "StatusGroup",
    "DesignResult",
    "DesignStatus",
    "Schedule",
    "schedule_delays",
    "nominal_design",
    "grade",
    "whatif",
    "WhatIfResult",
    "WhatIfRow",
    "WhatIfStatus",
]
