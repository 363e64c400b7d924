"""``guardian studio``: a local web page to edit a rule set, see its diagnostics and solve states.

The studio is part of the engine and knows no drones: it serves the files of one folder
(:mod:`engine.studio.workspace` keeps every path inside it), the engine's diagnostics and
answers (:mod:`engine.studio.app`), and a page whose assets ship in ``static/`` (no CDN, no
Node build). Its web packages come with the ``studio`` extra; ``engine.studio.command`` is the
light record ``guardian --help`` reads, so ``import engine`` never loads them.
"""
