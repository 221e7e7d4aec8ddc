"""Arithmetic in diagram values (``"= 2/3 * motor.tau_max"`` or ``"$motor.R"``) and over
signals (``legcosim plot --signals "hip.x - ref.x"``).

A small, safe evaluator over Python's ``ast``: numbers, + - * / // % **, unary signs,
parentheses, lists, dotted names (looked up in the diagram's ``params``) and a few math
functions. Nothing else is accepted. :func:`evaluate_signals` is the same language over
arrays (numpy arrays, or pint quantities of them), with signal elements ``hip.p[0]``.
"""
from __future__ import annotations

import ast
import functools
import math
import operator as op
from typing import Any, Callable

FUNCS: dict[str, Callable] = {
    "sqrt": math.sqrt, "sin": math.sin, "cos": math.cos, "tan": math.tan, "atan2": math.atan2,
    "asin": math.asin, "acos": math.acos, "atan": math.atan, "exp": math.exp, "log": math.log,
    "abs": abs, "min": min, "max": max, "radians": math.radians, "degrees": math.degrees,
}
CONSTS = {"pi": math.pi, "deg": math.pi / 180.0, "e": math.e}
_BIN = {ast.Add: op.add, ast.Sub: op.sub, ast.Mult: op.mul, ast.Div: op.truediv,
        ast.FloorDiv: op.floordiv, ast.Mod: op.mod, ast.Pow: op.pow}
_UN = {ast.USub: op.neg, ast.UAdd: op.pos}


class ExprError(ValueError):
    pass


MAX_DEPTH = 100          # nesting levels of an expression (a 995-term sum is refused)
MAX_INT = 2 ** 64        # integers beyond this are refused (999999999999**64 has 768 digits)


def _bounded(x):
    """``x`` if it is a sensible number: an int within MAX_INT, a finite float."""
    if isinstance(x, int) and not isinstance(x, bool) and abs(x) > MAX_INT:
        raise ExprError(f"integer too large (more than {MAX_INT:.3g} in magnitude)")
    if isinstance(x, float) and not math.isfinite(x):
        raise ExprError("the result is not finite (overflow)")
    return x


def _dotted(node) -> str | None:
    parts = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if isinstance(node, ast.Name):
        parts.append(node.id)
        return ".".join(reversed(parts))
    return None


@functools.lru_cache(maxsize=4096)  # a diagram load reads the same expressions again
def _parse(text: str):
    """The syntax tree of ``text``, checked for length and depth (ExprError otherwise)."""
    if len(text) > 2000:
        raise ExprError("expression too long")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as e:
        raise ExprError(f"invalid expression '{text.strip()}': {e.msg}") from None
    except (RecursionError, MemoryError):
        raise ExprError(f"expression nests too deeply (more than {MAX_DEPTH} levels)") \
            from None
    stack = [(tree, 0)]
    while stack:  # iteratively: the depth is checked before anything recurses
        node, d = stack.pop()
        if d > MAX_DEPTH:
            raise ExprError(f"expression nests too deeply (more than {MAX_DEPTH} levels)")
        stack.extend((c, d + 1) for c in ast.iter_child_nodes(node))
    return tree


def evaluate(text: str, lookup: Callable[[str], Any]) -> Any:
    """Evaluate ``text``; ``lookup(name)`` resolves dotted parameter names."""
    tree = _parse(text)

    def ev(n):
        if isinstance(n, ast.Expression):
            return ev(n.body)
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) \
                and not isinstance(n.value, bool):
            return n.value
        if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
            a, b = ev(n.left), ev(n.right)
            for x in (a, b):
                if not isinstance(x, (int, float)) or isinstance(x, bool):
                    raise ExprError(f"arithmetic on a non-number ({x!r})")
            if isinstance(n.op, ast.Pow) and (abs(b) > 64 or abs(a) > 1e12):
                raise ExprError("power too large")
            try:
                return _bounded(_BIN[type(n.op)](a, b))
            except ZeroDivisionError:
                raise ExprError("division by zero") from None
            except OverflowError:
                raise ExprError("overflow") from None
        if isinstance(n, ast.UnaryOp) and type(n.op) in _UN:
            a = ev(n.operand)
            if not isinstance(a, (int, float)) or isinstance(a, bool):
                raise ExprError(f"arithmetic on a non-number ({a!r})")
            return _bounded(_UN[type(n.op)](a))
        if isinstance(n, (ast.List, ast.Tuple)):
            return [ev(x) for x in n.elts]
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in FUNCS \
                and not n.keywords:
            args = [ev(a) for a in n.args]
            try:
                return FUNCS[n.func.id](*args)
            except (TypeError, ValueError, OverflowError) as e:
                raise ExprError(f"{n.func.id}(): {e}") from None
        name = _dotted(n)
        if name is not None:
            if name in CONSTS:
                return CONSTS[name]
            return lookup(name)
        raise ExprError(f"unsupported syntax in expression '{text.strip()}'")

    return ev(tree)


def _signal_name(n) -> str | None:
    """``hip.x`` or ``hip.p[0]`` (a dotted name, optionally indexed by an integer)."""
    if isinstance(n, ast.Subscript):
        base = _dotted(n.value)
        idx = n.slice
        if base is not None and isinstance(idx, ast.Constant) and isinstance(idx.value, int) \
                and not isinstance(idx.value, bool):
            return f"{base}[{idx.value}]"
        return None
    return _dotted(n)


def _signal_name_of(text: str) -> str | None:
    """``text`` itself if it is one signal name (``hip.x``, ``hip.p[0]``), else None."""
    try:
        tree = _parse(text)
    except ExprError:
        return None
    return text.strip() if _signal_name(tree.body) is not None else None


def signal_names(text: str) -> list[str]:
    """The signal names ``text`` reads, in order, once each (constants and functions not)."""
    tree = _parse(text)
    out: list[str] = []
    stack = [tree]
    while stack:
        n = stack.pop()
        name = _signal_name(n) if isinstance(n, (ast.Attribute, ast.Name, ast.Subscript)) \
            else None
        if name is not None:
            if name not in CONSTS and name not in out:
                out.append(name)
            continue
        if isinstance(n, ast.Call):
            stack.extend(reversed(n.args))
            continue
        stack.extend(reversed(list(ast.iter_child_nodes(n))))
    return out


def _array_funcs():
    import numpy as np

    return {"sqrt": np.sqrt, "sin": np.sin, "cos": np.cos, "tan": np.tan, "exp": np.exp,
            "log": np.log, "abs": np.abs, "atan2": np.arctan2, "hypot": np.hypot,
            "min": np.minimum, "max": np.maximum, "asin": np.arcsin, "acos": np.arccos,
            "atan": np.arctan}


def evaluate_signals(text: str, lookup: Callable[[str], Any]) -> Any:
    """Evaluate ``text`` over signals: ``lookup(name)`` gives an array (or a pint quantity)
    for ``hip.x`` or ``hip.p[0]``; arithmetic is numpy's (and pint's, for quantities, so
    that ``hip.x - ref.x`` keeps ``m`` and ``hip.x - hip.q`` is refused)."""
    tree = _parse(text)
    funcs = _array_funcs()

    def ev(n):
        if isinstance(n, ast.Expression):
            return ev(n.body)
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) \
                and not isinstance(n.value, bool):
            return n.value
        if isinstance(n, ast.BinOp) and type(n.op) in _BIN:
            a, b = ev(n.left), ev(n.right)
            try:
                return _BIN[type(n.op)](a, b)
            except ZeroDivisionError:
                raise ExprError("division by zero") from None
            except Exception as e:  # noqa: BLE001 - pint's DimensionalityError and friends
                raise ExprError(str(e)) from None
        if isinstance(n, ast.UnaryOp) and type(n.op) in _UN:
            return _UN[type(n.op)](ev(n.operand))
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id in funcs \
                and not n.keywords:
            args = [ev(a) for a in n.args]
            try:
                return funcs[n.func.id](*args)
            except Exception as e:  # noqa: BLE001 - wrong arguments, units a function refuses
                raise ExprError(f"{n.func.id}(): {e}") from None
        name = _signal_name(n) if isinstance(n, (ast.Attribute, ast.Name, ast.Subscript)) \
            else None
        if name is not None:
            if name in CONSTS:
                return CONSTS[name]
            return lookup(name)
        raise ExprError(f"unsupported syntax in expression '{text.strip()}' (signals, numbers, "
                        "+ - * / **, parentheses and " + ", ".join(funcs) + ")")

    return ev(tree)
