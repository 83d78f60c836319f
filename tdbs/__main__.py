"""``python -m tdbs``: the ``tdbs`` command."""

import sys

from .cli import main

sys.exit(main())
