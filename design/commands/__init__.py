"""Sub-commands of ``delaysched`` (one module each, discovered by :mod:`design.cli`)."""
