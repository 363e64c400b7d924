"""``python -m engine`` is the ``guardian`` command."""

import sys

try:  # Ctrl-C while the modules load is an interruption too: exit 130, no traceback
    from engine.cli import main
except KeyboardInterrupt:
    print("guardian: interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
