"""``python -m railsusp_jax.cli``: the ``railsusp`` command."""

from ._main import main

raise SystemExit(main())
