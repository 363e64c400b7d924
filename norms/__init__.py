"""Rule sets as legal experts edit them (``*.norms``), their scenario states and tests: data only
(the highway testbed's Python is the ``highway`` package)."""
