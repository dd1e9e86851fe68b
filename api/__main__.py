"""``python -m api``: the torquewatch command line."""

from .cli import main

raise SystemExit(main())
