"""The per-drone GUARDIAN implementation as it was before the vectorised step (issue 13):
``world``, ``red``, ``rewards``, ``facts`` and ``env`` copied from ``learning`` at 11e4ff6.

Kept only here, as the oracle of tests/learning/test_vectorised.py (and the "old" column of
benchmarks/guardian_step.py); never imported by ``learning``.  Do not edit it to follow
later changes: a deliberate change of the world's trajectories is a new environment version
(docs/environment.md), and then this oracle is retired with the version it describes.
"""
