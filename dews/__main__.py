"""``python -m dews ...`` is ``guardian dews ...``."""

import sys

from .cli import main

sys.exit(main())
