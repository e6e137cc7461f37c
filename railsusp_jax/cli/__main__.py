"""``python -m railsusp_jax.cli``: the ``railsusp`` command, as the console script runs it."""

from ._entry import main

raise SystemExit(main())
