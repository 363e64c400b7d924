"""``python -m engine`` and the installed ``guardian`` script (``engine.__main__:run``)."""

import sys


def run() -> int:
    """The ``guardian`` command, with Ctrl-C while its modules load an interruption too: exit 130,
    one line, no traceback (``engine.cli`` itself catches it once running)."""
    try:
        from engine.cli import main
    except KeyboardInterrupt:
        print("guardian: interrupted", file=sys.stderr)
        return 130
    return main()


if __name__ == "__main__":
    sys.exit(run())
