"""``python -m highway`` is ``guardian highway``."""

from highway import main

raise SystemExit(main())
