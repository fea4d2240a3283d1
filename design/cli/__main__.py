"""``python -m design.cli``: the same as the ``delaysched`` command."""

from design.cli import main

raise SystemExit(main())
