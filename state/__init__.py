"""STATE: threat-conditioned trajectory synthesis (dissertation chapter 3; docs/state.md).

Modules: ``data`` (the real shapes and labels), ``geo`` (the geographic tensor F), ``encoders``
(``clip``: a CLIP vision tower from a local checkpoint), ``model`` (G, M^V, M^T and their
losses), ``train`` (and the unseen-region split), ``reconstruct``, ``altitude``, ``generate``,
``baselines``, ``metrics``, ``evaluate``, ``adapters`` (DEWS's verdict on generated flights, the
airspace rules) and the ``guardian state`` CLI (``cli``). Importing this
package is light: torch comes with the modules that need it.
"""

__all__: list[str] = []
