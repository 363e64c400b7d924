"""``guardian studio``: a local web page to edit a rule set, see its diagnostics and solve states.

The studio is part of the engine and knows no drones: it serves the files of one folder
(:mod:`engine.studio.workspace` keeps every path inside it), the engine's diagnostics and
answers (:mod:`engine.studio.app`): a solve with each action's verdict and, with objectives,
the Pareto front (:mod:`engine.studio.verdicts`), the views other packages register
(:mod:`engine.studio.views`), the scenario tests and the diff against the saved version
(:mod:`engine.studio.scenario_panel`); and a page whose assets ship in ``static/`` (no CDN, no
Node build). Its web packages come with the ``studio`` extra; ``engine.studio.command`` is the
light record ``guardian --help`` reads, so ``import engine`` never loads them.
"""
