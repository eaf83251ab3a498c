"""Sweep assertions (``check:`` in a spec, run with ``--check``): a small, safe expression language.

An assertion is parsed with :mod:`ast` and only these parts are accepted; nothing
is ever passed to ``eval``:

* numbers, strings (``'converged'``), ``true``/``false``, lists/tuples (for ``in``);
* comparisons ``< <= > >= == != in not in`` (chains allowed: ``0.1 < x < 0.3``);
* ``and``, ``or``, ``not``; ``+ - * /`` and unary minus;
* the names in :data:`NAMES` (a point's results) and the status words in :data:`STATUS_WORDS`
  (``status == converged`` is the same as ``status == 'converged'``);
* the functions in :data:`FUNCTIONS`.

A point fails an assertion when it evaluates to false or needs a value the point
does not have (a failed point has no final RMS).
"""

from __future__ import annotations

import ast
import difflib
import operator
from dataclasses import dataclass

from ilcrun.errors import ConfigError

NAMES = {
    "status": "the run's status: completed, converged, diverged, aborted, failed, interrupted",
    "final_rms_um": "RMS error of the last iteration, um",
    "final_rms_pct": "RMS error of the last iteration, % of stroke",
    "final_max_um": "MAX |error| of the last iteration, um",
    "final_max_pct": "MAX |error| of the last iteration, % of stroke",
    "initial_rms_pct": "RMS error of iteration 0, % of stroke",
    "best_rms_pct": "lowest RMS error of any iteration, % of stroke",
    "noise_floor_pct": "the rig's noise floor, % of stroke",
    "final_over_floor": "final RMS / noise floor",
    "iterations": "iterations recorded (initial one included)",
    "converged_at": "first iteration from which the convergence rule holds to the end (missing if never)",
    "wall_s": "wall time of the point, s",
}
STATUS_WORDS = ("completed", "converged", "diverged", "aborted", "failed", "interrupted")
FUNCTIONS = {
    "rms_pct_at": (1, "rms_pct_at(i): RMS error of iteration i (negative counts from the end), % of stroke"),
    "max_rms_pct_after": (1, "max_rms_pct_after(i): highest RMS error of iterations i, i+1, ... , % of stroke"),
    "max_max_pct_after": (1, "max_max_pct_after(i): highest MAX |error| of iterations i, i+1, ..., % of stroke"),
    "param": (1, "param('controller.learning_gain'): the point's value of a swept key"),
    "abs": (1, "abs(x)"),
    "min": (None, "min(a, b, ...)"),
    "max": (None, "max(a, b, ...)"),
}
_CMP = {ast.Lt: operator.lt, ast.LtE: operator.le, ast.Gt: operator.gt, ast.GtE: operator.ge,
        ast.Eq: operator.eq, ast.NotEq: operator.ne,
        ast.In: lambda a, b: a in b, ast.NotIn: lambda a, b: a not in b}
_BIN = {ast.Add: operator.add, ast.Sub: operator.sub, ast.Mult: operator.mul, ast.Div: operator.truediv}
_CONST_NAMES = {"true": True, "false": False, "True": True, "False": False}


class Missing(Exception):
    """A value the assertion needs is not available for this point."""


@dataclass
class Check:
    text: str
    tree: ast.AST
    where: str
    key: str

    def evaluate(self, row: dict) -> tuple[bool, str]:
        """(passed, why-not) for one summary row."""
        try:
            ok = _eval(self.tree, row)
        except Missing as exc:
            return False, str(exc)
        except ZeroDivisionError:
            return False, "division by zero"
        except TypeError as exc:
            return False, f"cannot evaluate: {exc}"
        return bool(ok), ("" if ok else "false")


def parse_check(text: str, where: str, key: str) -> Check:
    """Parse and vet one assertion; a bad one raises ConfigError naming its key and line."""
    def bad(msg):
        return ConfigError(f"{key}: {msg} in assertion '{text}'", where=where)

    if not isinstance(text, str) or not text.strip():
        raise bad("empty assertion")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise bad(f"syntax error ({exc.msg})") from None
    for node in ast.walk(tree):
        if isinstance(node, (ast.Expression, ast.Load, ast.And, ast.Or, ast.Not, ast.USub, ast.UAdd,
                             ast.Tuple, ast.List, ast.BoolOp, ast.UnaryOp)) or type(node) in _CMP \
                or type(node) in _BIN:
            if isinstance(node, ast.UnaryOp) and not isinstance(node.op, (ast.Not, ast.USub, ast.UAdd)):
                raise bad("only 'not' and unary minus are allowed")
            continue
        if isinstance(node, ast.Compare):
            continue
        if isinstance(node, ast.BinOp):
            if type(node.op) not in _BIN:
                raise bad("only + - * / are allowed")
            continue
        if isinstance(node, ast.Constant):
            if not isinstance(node.value, (int, float, str)):
                raise bad(f"constant {node.value!r} is not allowed")
            continue
        if isinstance(node, ast.Name):
            if node.id in NAMES or node.id in STATUS_WORDS or node.id in _CONST_NAMES or node.id in FUNCTIONS:
                continue
            known = list(NAMES) + list(STATUS_WORDS) + list(FUNCTIONS)
            guess = difflib.get_close_matches(node.id, known, n=1, cutoff=0.6)
            hint = f" (did you mean '{guess[0]}'?)" if guess else f" (known: {', '.join(NAMES)})"
            raise bad(f"unknown name '{node.id}'{hint}")
        if isinstance(node, ast.Call):
            if not isinstance(node.func, ast.Name) or node.func.id not in FUNCTIONS:
                name = node.func.id if isinstance(node.func, ast.Name) else ast.unparse(node.func)
                raise bad(f"unknown function '{name}' (known: {', '.join(FUNCTIONS)})")
            if node.keywords:
                raise bad(f"{node.func.id}() takes positional arguments only")
            arity = FUNCTIONS[node.func.id][0]
            if arity is not None and len(node.args) != arity:
                raise bad(f"{node.func.id}() takes {arity} argument{'s' if arity != 1 else ''}, "
                          f"got {len(node.args)}")
            if arity is None and not node.args:
                raise bad(f"{node.func.id}() needs at least one argument")
            continue
        raise bad(f"'{type(node).__name__}' expressions are not allowed")
    return Check(text.strip(), tree.body, where, key)


def _need(row, name):
    v = row.get(name)
    if v is None or v != v:  # None or NaN
        raise Missing(f"{name} is missing (status {row.get('status')})")
    return v


def _series(row, key, label):
    s = row.get(key)
    if not s:
        raise Missing(f"{label}: no iterations recorded (status {row.get('status')})")
    return s


def _call(name, args, row):
    if name == "abs":
        return abs(args[0])
    if name in ("min", "max"):
        return (min if name == "min" else max)(args)
    if name == "param":
        params = row.get("params") or {}
        if args[0] not in params:
            raise Missing(f"param({args[0]!r}): not a swept key (swept: {', '.join(params) or 'none'})")
        return params[args[0]]
    i = int(args[0])
    if name == "rms_pct_at":
        s = _series(row, "rms_pct_series", name)
        if not -len(s) <= i < len(s):
            raise Missing(f"rms_pct_at({i}): the run has iterations 0..{len(s) - 1}")
        return s[i]
    s = _series(row, "rms_pct_series" if name == "max_rms_pct_after" else "max_pct_series", name)
    tail = s[i:]
    if not tail:
        raise Missing(f"{name}({i}): the run has iterations 0..{len(s) - 1}")
    return max(tail)


def _eval(node, row):
    if isinstance(node, ast.Constant):
        return node.value
    if isinstance(node, ast.Name):
        if node.id in _CONST_NAMES:
            return _CONST_NAMES[node.id]
        if node.id in STATUS_WORDS:
            return node.id
        return _need(row, node.id)
    if isinstance(node, (ast.Tuple, ast.List)):
        return tuple(_eval(e, row) for e in node.elts)
    if isinstance(node, ast.BoolOp):
        if isinstance(node.op, ast.And):
            return all(_eval(v, row) for v in node.values)
        return any(_eval(v, row) for v in node.values)
    if isinstance(node, ast.UnaryOp):
        v = _eval(node.operand, row)
        return (not v) if isinstance(node.op, ast.Not) else (-v if isinstance(node.op, ast.USub) else +v)
    if isinstance(node, ast.BinOp):
        return _BIN[type(node.op)](_eval(node.left, row), _eval(node.right, row))
    if isinstance(node, ast.Compare):
        left = _eval(node.left, row)
        for op, comp in zip(node.ops, node.comparators):
            right = _eval(comp, row)
            if not _CMP[type(op)](left, right):
                return False
            left = right
        return True
    if isinstance(node, ast.Call):
        return _call(node.func.id, [_eval(a, row) for a in node.args], row)
    raise TypeError(f"unsupported expression {type(node).__name__}")  # vetted by parse_check
