"""``python -m engine`` is the ``guardian`` command."""

import sys

from engine.cli import main

sys.exit(main())
