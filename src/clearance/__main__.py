"""``python -m clearance`` is the same as the ``clearance`` console script."""

from clearance.cli import main

raise SystemExit(main())
