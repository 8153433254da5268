"""An RDDL instance's factored graph, read from its grounded CPFs and reward with the non-fluents evaluated.

RDDL states each next-state fluent's conditional probability function and the reward as expressions, so the
graph is in the file. Read syntactically, a ground CPF names every fluent an aggregation ranges over: SysAdmin's
``running___c1'`` sums ``CONNECTED(?y, c1) ^ running(?y)`` over all computers. :func:`fold` evaluates what the
instance's non-fluents decide (``False ^ running___c2`` is ``False``, whatever ``running___c2`` is; ``if`` on a
constant takes one branch; ``0 * x`` is 0), so a fluent is a parent only where it can change the value.
Intermediate and derived fluents are followed through to the state and action fluents they read.

The same evaluator, given every fluent's value, computes the reward's terms, which the env reports in
``info["reward_components"]``: the reward is split into the terms of its top-level sum (a sum over objects
grounds into one), each a component with its own parents.
"""

from __future__ import annotations

import itertools
import math
import operator
from typing import Mapping

UNKNOWN = object()  # a value that depends on a fluent not given (or on chance)

_ARITHMETIC = {"+": operator.add, "-": operator.sub, "*": operator.mul, "/": operator.truediv}
_RELATIONAL = {">=": operator.ge, "<=": operator.le, "<": operator.lt, ">": operator.gt, "==": operator.eq,
               "~=": operator.ne}
_FUNCTIONS = {"abs": abs, "min": min, "max": max, "pow": math.pow, "exp": math.exp, "log": math.log,
              "sqrt": math.sqrt, "floor": math.floor, "ceil": math.ceil, "round": round, "sin": math.sin,
              "cos": math.cos, "tan": math.tan, "sgn": lambda x: (x > 0) - (x < 0), "div": operator.floordiv,
              "mod": operator.mod, "hypot": math.hypot, "tanh": math.tanh}
_DETERMINISTIC = {"KronDelta", "DiracDelta"}


def children(expr) -> list:
    """The sub-expressions of an expression (a pvar's and a constant's: none)."""
    if expr.etype[0] in ("pvar", "constant"):
        return []
    out = []
    for arg in expr.args if isinstance(expr.args, (list, tuple)) else [expr.args]:
        if hasattr(arg, "etype"):
            out.append(arg)
        elif isinstance(arg, (list, tuple)):
            out.extend(a for a in arg if hasattr(a, "etype"))
    return out


def fold(expr, values: Mapping, parents_of: Mapping) -> tuple[object, frozenset]:
    """``(value, parents)`` of a grounded expression: its value where ``values`` (non-fluents, or every fluent)
    decide it, else :data:`UNKNOWN`; and the fluents it can depend on. ``parents_of`` maps an intermediate or
    derived fluent to the state and action fluents it reads; any other name not in ``values`` is its own parent."""
    kind, op = expr.etype
    if kind == "constant":
        return expr.args, frozenset()
    if kind == "pvar":
        name = expr.args[0]
        if name in values:
            return values[name], frozenset()
        if name.startswith("@"):  # an object literal of an enumerated type
            return name, frozenset()
        return UNKNOWN, frozenset(parents_of.get(name, (name,)))
    if kind == "control" and op == "if":
        condition, then, otherwise = (fold(a, values, parents_of) for a in children(expr))
        if condition[0] is not UNKNOWN:
            return then if condition[0] else otherwise
        value = then[0] if then[0] is not UNKNOWN and then[0] == otherwise[0] else UNKNOWN
        return value, condition[1] | then[1] | otherwise[1]
    args = [fold(a, values, parents_of) for a in children(expr)]
    known = [v for v, _ in args if v is not UNKNOWN]
    deps = frozenset().union(*(d for v, d in args if v is UNKNOWN)) if args else frozenset()
    if kind == "boolean" and op in ("^", "&", "|"):
        decisive = op == "|"  # one true argument decides an or, one false an and
        if any(bool(v) == decisive for v in known):
            return decisive, frozenset()
        return (not decisive if len(known) == len(args) else UNKNOWN), deps
    if kind == "arithmetic" and op == "*" and any(v == 0 for v in known):
        return 0, frozenset()
    if len(known) < len(args) or (kind == "randomvar" and op not in _DETERMINISTIC):
        return UNKNOWN, frozenset().union(*(d for _, d in args)) if args else frozenset()
    return _apply(kind, op, known), frozenset()


def _apply(kind: str, op: str, args: list):
    """The value of a deterministic operation on known arguments."""
    if kind == "arithmetic":
        if len(args) == 1:
            return -args[0] if op == "-" else args[0]
        out = args[0]
        for a in args[1:]:
            out = _ARITHMETIC[op](out, a)
        return out
    if kind == "relational":
        return _RELATIONAL[op](*args)
    if kind == "boolean":
        if op == "~":
            return not args[0]
        if op == "=>":
            return (not args[0]) or bool(args[1])
        if op == "<=>":
            return bool(args[0]) == bool(args[1])
    if kind == "func" and op in _FUNCTIONS:
        return _FUNCTIONS[op](*args)
    if kind == "randomvar":  # KronDelta / DiracDelta: their argument
        return args[0]
    if kind == "aggregation":
        return {"sum": sum, "prod": math.prod, "minimum": min, "maximum": max, "forall": all, "exists": any,
                "avg": lambda a: sum(a) / len(a)}[op](args)
    return UNKNOWN  # an operation this evaluator does not compute: its value stays open (its parents none)


def reward_terms(expr) -> list:
    """The terms of the reward's top-level sum: ``a + b - c`` is ``[a, b, -c]`` (signs kept by
    :func:`term_value`)."""
    kind, op = expr.etype
    args = children(expr)
    if kind == "arithmetic" and op == "+":
        return [t for a in args for t in reward_terms(a)]
    if kind == "arithmetic" and op == "-" and len(args) == 2:
        return reward_terms(args[0]) + [("-", t) for t in reward_terms(args[1])]
    return [expr]


def term_value(term, values: Mapping) -> float:
    negate = isinstance(term, tuple)
    value, _ = fold(term[1] if negate else term, values, {})
    if value is UNKNOWN:
        raise ValueError("an RDDL reward term could not be evaluated from the step's fluents")
    return -float(value) if negate else float(value)


def term_parents(term, non_fluents: Mapping, parents_of: Mapping) -> frozenset:
    return fold(term[1] if isinstance(term, tuple) else term, non_fluents, parents_of)[1]


def fluent_parents(grounded, non_fluents: Mapping) -> dict[str, frozenset]:
    """Each intermediate and derived fluent's state and action parents, following the intermediate fluents it
    reads (pyRDDLGym's grounded levels do not order those within one level, so they are resolved on demand)."""
    inner = set(grounded.interm_fluents) | set(grounded.derived_fluents)
    parents_of: dict[str, frozenset] = {}

    class _OnDemand(dict):
        def get(self, name, default=None):
            if name not in inner:
                return default
            if name not in parents_of:
                if name in resolving:
                    raise ValueError(f"RDDL fluent {name!r} depends on itself")
                resolving.add(name)
                parents_of[name] = fold(grounded.cpfs[name][1], non_fluents, self)[1]
                resolving.discard(name)
            return parents_of[name]

    resolving: set[str] = set()
    lookup = _OnDemand()
    for name in inner:
        lookup.get(name)
    return parents_of


def lifted_parents(model, expr, binding: Mapping[str, str]) -> set[str]:
    """The grounded state, action and next-state fluents a lifted expression names, where pyRDDLGym's grounder
    cannot ground the domain: a variable ``binding`` gives is that object, any other (a quantifier's) ranges over
    every object of its type, and intermediate and derived fluents are followed to what they name. Non-fluents
    are not evaluated, so this is a superset of the grounded graph, which is safe for a mask."""
    memo: dict[str, set[str]] = {}

    def visit(e, bound) -> set[str]:
        if e.etype[0] != "pvar":
            return set().union(*(visit(c, bound) for c in children(e)))
        name, args = e.args
        base, primed = (name[:-1], "'") if name.endswith("'") else (name, "")
        kind = model.variable_types.get(base)
        if kind in (None, "non-fluent") or name.startswith("@"):
            return set()
        types = model.variable_params.get(base, [])
        choices = [[_object(a, bound, t, model)] if _object(a, bound, t, model) else model.type_to_objects[t]
                   for a, t in zip(args or [], types)]
        out = set()
        for objects in itertools.product(*choices):
            grounded = model.ground_var(base, list(objects))
            if kind in ("interm-fluent", "derived-fluent"):
                if grounded not in memo:
                    memo[grounded] = set()  # a cycle stops here
                    params, body = model.cpfs[base]
                    memo[grounded] = visit(body, {v: o for (v, _), o in zip(params, objects)})
                out |= memo[grounded]
            else:
                out.add(grounded + primed)
        return out

    return visit(expr, dict(binding))


def _object(arg, bound: Mapping[str, str], type_: str, model) -> str | None:
    """The object a lifted pvar argument names, or None where it ranges over its type."""
    if isinstance(arg, str) and arg.startswith("?"):
        return bound.get(arg)
    if isinstance(arg, str):
        name = arg.lstrip("@")
        return name if name in model.type_to_objects.get(type_, ()) else None
    return None  # a nested expression as an argument: any object
