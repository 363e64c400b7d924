"""The syntax tree of a rule file, as a public read-only view (``Program.normfile``).

Consumers that must recognise a shape of rule (GUARDIAN's check that the HQ's orders are the
seed's norm 3, so that suggestion masks can be read from the drones' own answer) read the tree
through these names instead of ``engine.language``, whose modules may change with the grammar.
The classes are frozen dataclasses; build nothing from them but comparisons and walks.
"""

from engine.language.ast import (  # noqa: F401  (re-exported)
    Action,
    Anon,
    Atom,
    BinOp,
    Comparison,
    Const,
    Constraint,
    Define,
    EffectGroup,
    FactArg,
    FactDecl,
    Func,
    Include,
    Invariant,
    Neg,
    Norm,
    NormFile,
    Num,
    Objective,
    ObjectiveElement,
    Param,
    StateLiteral,
    StatusLiteral,
    Str,
    Var,
)
