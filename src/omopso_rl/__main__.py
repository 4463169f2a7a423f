"""``python -m omopso_rl`` is the ``omopso-rl`` command."""

import sys

from .cli import main

sys.exit(main())
