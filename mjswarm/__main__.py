"""``python -m mjswarm ...`` is the ``mjswarm`` command."""

from mjswarm.cli import main

raise SystemExit(main())
