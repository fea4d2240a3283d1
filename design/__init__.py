"""design: gain synthesis, delay scheduling, simulation and execution on top of :mod:`ctcr`.

Sub-packages, one concept each:

- :mod:`design.synthesis` nominal gains, the alpha and structured searches, grading, what-if;
- :mod:`design.schedule` delay scheduling on the sample grid;
- :mod:`design.twin` the simulated rig (the cart-pendulum's nonlinear twin) and scenarios;
- :mod:`design.execution` the process pool, Dask, the candidate store, atomic writes;
- :mod:`design.cli` the ``delaysched`` command line, one module per command;
- :mod:`design.paper` the main job: the seed paper's cart-pendulum end to end.
"""

from .schedule import Schedule, schedule_delays
from .synthesis import (
    DesignResult,
    DesignSpec,
    DesignStatus,
    Grade,
    GradeStatus,
    WhatIfResult,
    WhatIfRow,
    WhatIfStatus,
    grade,
    nominal_design,
    parse_design,
    run_design,
    whatif,
)

__all__ = [
    "Schedule",
    "schedule_delays",
    "DesignSpec",
    "parse_design",
    "nominal_design",
    "grade",
    "run_design",
    "whatif",
    "Grade",
    "GradeStatus",
    "DesignResult",
    "DesignStatus",
    "WhatIfResult",
    "WhatIfRow",
    "WhatIfStatus",
]
