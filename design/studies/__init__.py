"""Studies around a design: what-if sweeps of one or two parameters, schedule-or-retune."""

from design.studies.whatif import parse_vary, whatif, whatif_grid
from design.studies.whatif_results import WhatIfResult, WhatIfRow, WhatIfStatus

__all__ = ["whatif", "whatif_grid", "parse_vary", "WhatIfResult", "WhatIfRow", "WhatIfStatus"]
