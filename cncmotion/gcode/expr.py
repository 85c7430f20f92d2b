"""RS274NGC values: numbers, ``#`` parameters and ``[ ]`` expressions, as LinuxCNC's interpreter reads them.

A small evaluator of its own grammar (never Python's ``eval``).  The text it reads is a *compact* line:
lower case, blanks removed, comments gone (``execute.compact_line`` makes it), with the 1-based source
column of every character beside it.  A value is compiled once into a closure ``f(env) -> float`` so
that a loop body is parsed once and evaluated many times.

Grammar (LinuxCNC 2.9, ``interp_read.cc`` and the "G-code overview" of its manual)::

    value     := number | '#' ref | '[' expr ']' | function | ('+' | '-') value
    ref       := digits | '<' name '>' | '#' ref | '[' expr ']'
    function  := ('abs' | 'acos' | 'asin' | 'cos' | 'exp' | 'fix' | 'fup' | 'ln' | 'round' | 'sin'
                  | 'sqrt' | 'tan') '[' expr ']'  |  'atan' '[' expr ']' '/' '[' expr ']'
                  |  'exists' '[' '#' '<' name '>' ']'
    expr      := value (binop value)*

Binary operators, loosest first, each level left-associative: ``and or xor``; ``eq ne gt ge lt le``;
``+ -``; ``* / mod``; ``**``.  Angles are in degrees.  ``eq``/``ne`` compare within 1e-4 (LinuxCNC's
TOLERANCE_EQUAL); ``mod`` is non-negative for a positive divisor as ``fmod`` then ``+ |b|``; ``fix``
rounds down, ``fup`` up, ``round`` halves away from zero; ``and``/``or``/``xor`` read non-zero as true.
Errors (division by zero, square root of a negative number, a bracket not closed, ...) are
:class:`ExprError` with the column of the offending text.
"""

from __future__ import annotations

import math

TOLERANCE_EQUAL = 1e-4
"""LinuxCNC's tolerance of ``eq`` / ``ne`` and of parameter indices that must be whole."""

MAX_NESTING = 100
"""Deepest nesting of brackets and parameter references read (bounds recursion on hostile input)."""


class ExprError(Exception):
    """A fault in a value at 1-based ``col`` of the source line: ``what`` happened, ``expected`` instead."""

    def __init__(self, col, what, expected=None):
        super().__init__(what)
        self.col, self.what, self.expected = col, what, expected


def _checked(name, f):
    def g(x, col):
        try:
            return f(x)
        except (ValueError, OverflowError):
            raise ExprError(col, f"{name.upper()}[{x:g}] is undefined", _DOMAIN[name]) from None
    return g


_DOMAIN = {"acos": "an argument in [-1, 1]", "asin": "an argument in [-1, 1]", "ln": "an argument > 0",
           "sqrt": "an argument >= 0", "exp": "an argument that keeps EXP finite", "tan": "an angle away from +-90 deg"}


def _round(x):
    return float(math.floor(x + 0.5)) if x >= 0 else -float(math.floor(-x + 0.5))


def _sqrt(x):
    if x < 0:
        raise ValueError
    return math.sqrt(x)


def _ln(x):
    if x <= 0:
        raise ValueError
    return math.log(x)


def _acos(x):
    return math.degrees(math.acos(x))


def _asin(x):
    return math.degrees(math.asin(x))


UNARY = {
    "abs": lambda x, col: abs(x),
    "acos": _checked("acos", _acos),
    "asin": _checked("asin", _asin),
    "cos": lambda x, col: math.cos(math.radians(x)),
    "exp": _checked("exp", math.exp),
    "fix": lambda x, col: float(math.floor(x)),
    "fup": lambda x, col: float(math.ceil(x)),
    "ln": _checked("ln", _ln),
    "round": lambda x, col: _round(x),
    "sin": lambda x, col: math.sin(math.radians(x)),
    "sqrt": _checked("sqrt", _sqrt),
    "tan": lambda x, col: math.tan(math.radians(x)),
}
# longest names first, so "atan" is not read as "a" and "tan" elsewhere
_FUNCTION_NAMES = sorted([*UNARY, "atan", "exists"], key=len, reverse=True)


def _div(a, b, col):
    if b == 0.0:
        raise ExprError(col, "division by zero", "a non-zero divisor")
    return a / b


def _mod(a, b, col):
    if b == 0.0:
        raise ExprError(col, "MOD by zero", "a non-zero divisor")
    r = math.fmod(a, b)
    return r + abs(b) if r < 0 else r


def _pow(a, b, col):
    if a < 0 and b != math.floor(b):
        raise ExprError(col, f"{a:g} ** {b:g}: a negative number to a non-integer power", "a whole exponent")
    if a == 0 and b < 0:
        raise ExprError(col, "0 ** a negative power", "a positive exponent")
    try:
        return math.pow(a, b)
    except OverflowError:
        raise ExprError(col, f"{a:g} ** {b:g} is too large", "a finite result") from None


BINARY = {  # name: (precedence, function(a, b, col))
    "**": (6, _pow),
    "*": (5, lambda a, b, col: a * b), "/": (5, _div), "mod": (5, _mod),
    "+": (4, lambda a, b, col: a + b), "-": (4, lambda a, b, col: a - b),
    "eq": (3, lambda a, b, col: 1.0 if abs(a - b) < TOLERANCE_EQUAL else 0.0),
    "ne": (3, lambda a, b, col: 0.0 if abs(a - b) < TOLERANCE_EQUAL else 1.0),
    "gt": (3, lambda a, b, col: 1.0 if a > b else 0.0), "ge": (3, lambda a, b, col: 1.0 if a >= b else 0.0),
    "lt": (3, lambda a, b, col: 1.0 if a < b else 0.0), "le": (3, lambda a, b, col: 1.0 if a <= b else 0.0),
    "and": (2, lambda a, b, col: 0.0 if a == 0.0 or b == 0.0 else 1.0),
    "or": (2, lambda a, b, col: 1.0 if a != 0.0 or b != 0.0 else 0.0),
    "xor": (2, lambda a, b, col: 1.0 if (a != 0.0) != (b != 0.0) else 0.0),
}
_OPERATOR_NAMES = ("**", "*", "/", "+", "-", "mod", "eq", "ne", "gt", "ge", "lt", "le", "and", "or", "xor")
_EXPECT_VALUE = "a number, a #parameter, a [expression] or a function like SIN[...]"


class Reader:
    """Reads values from a compact line ``text`` (with ``cols[i]`` the source column of ``text[i]``).

    ``read_value(i)`` and ``read_ref(i)`` return (closure, next index); a closure takes the
    parameter environment (see ``execute.Params``: ``numbered(index, col)``, ``named(name, col)``,
    ``exists(name)``)."""

    def __init__(self, text, cols):
        self.text = text
        self.cols = cols
        self.depth = 0

    def col(self, i):
        return self.cols[i] if i < len(self.cols) else (self.cols[-1] + 1 if self.cols else 1)

    def fail(self, i, what, expected=None):
        raise ExprError(self.col(i), what, expected)

    def _deeper(self, i):
        self.depth += 1
        if self.depth > MAX_NESTING:
            self.fail(i, f"brackets or parameter references nested more than {MAX_NESTING} deep",
                      f"at most {MAX_NESTING} levels")

    # --- numbers ----------------------------------------------------------------------------------
    def read_number(self, i):
        t = self.text
        j = i
        n = len(t)
        if j < n and t[j] in "+-":
            j += 1
        start_digits = j
        while j < n and (t[j].isdigit() or t[j] == "."):
            j += 1
        body = t[start_digits:j]
        if body.count(".") > 1:
            self.fail(i + body.index(".", body.index(".") + 1) + (start_digits - i),
                      "second decimal point in a number", "one number per word")
        if not body or body == ".":
            got = repr(t[j]) if j < n else "end of line"
            self.fail(j if j < n else i, f"a value was expected (found {got})", _EXPECT_VALUE)
        value = float(t[i:j])
        if not math.isfinite(value):
            self.fail(i, "number is too large", "a finite number")
        return value, j

    # --- values ------------------------------------------------------------------------------------
    def read_value(self, i):
        """A value at ``text[i]``: (closure or float constant, next index)."""
        t = self.text
        if i >= len(t):
            self.fail(i, "a value was expected (found end of line)", _EXPECT_VALUE)
        ch = t[i]
        if ch.isdigit() or ch == ".":
            return self.read_number(i)
        if ch in "+-":
            if i + 1 < len(t) and (t[i + 1].isdigit() or t[i + 1] == "."):
                return self.read_number(i)
            self._deeper(i)
            inner, j = self.read_value(i + 1)
            self.depth -= 1
            if ch == "+":
                return inner, j
            if isinstance(inner, float):
                return -inner, j
            return (lambda env: -inner(env)), j
        if ch == "[":
            return self.read_bracket(i)
        if ch == "#":
            ref, j = self.read_ref(i + 1)
            return ref, j
        if ch.isalpha():
            for name in _FUNCTION_NAMES:
                if t.startswith(name, i):
                    return self.read_function(name, i)
        got = repr(ch)
        self.fail(i, f"a value was expected (found {got})", _EXPECT_VALUE)

    def read_bracket(self, i):
        """``[expr]`` at ``text[i] == '['``."""
        self._deeper(i)
        value, j = self.read_expr(i + 1, i)
        self.depth -= 1
        return value, j

    def read_expr(self, i, open_at):
        """The expression after the '[' at ``open_at``, up to its ']'; (closure, index after ']')."""
        t = self.text
        program = []    # postfix: (None, operand) or (function, col); evaluated by a loop, not by recursion
        operators = []  # (precedence, function, col)
        value, i = self.read_value(i)
        program.append((None, value))
        while True:
            if i >= len(t):
                self.fail(open_at, "'[' is not closed", "']' to close the expression")
            if t[i] == "]":
                i += 1
                break
            name = next((op for op in _OPERATOR_NAMES if t.startswith(op, i)), None)
            if name is None:
                self.fail(i, f"unknown operator {t[i:i + 3]!r} in an expression",
                          "an operator (** * / MOD + - EQ NE GT GE LT LE AND OR XOR) or ']'")
            prec, fn = BINARY[name]
            col = self.col(i)
            while operators and operators[-1][0] >= prec:
                program.append(operators.pop()[1:])
            operators.append((prec, fn, col))
            value, i = self.read_value(i + len(name))
            program.append((None, value))
        while operators:
            program.append(operators.pop()[1:])
        return _compiled(program), i

    def read_function(self, name, i):
        t = self.text
        j = i + len(name)
        col = self.col(i)
        if j >= len(t) or t[j] != "[":
            self.fail(j, f"{name.upper()} without '[' after it", f"{name.upper()}[expression]")
        if name == "exists":
            self._deeper(j)
            k = j + 1
            if not t.startswith("#<", k):
                self.fail(k, "EXISTS of something that is not a named parameter", "EXISTS[#<name>]")
            end = t.find(">", k + 2)
            if end < 0:
                self.fail(k, "named parameter '#<' without '>'", "#<name>")
            pname = t[k + 2:end]
            if end + 1 >= len(t) or t[end + 1] != "]":
                self.fail(end + 1, "EXISTS[#<name> not closed", "']'")
            self.depth -= 1
            return (lambda env: 1.0 if env.exists(pname) else 0.0), end + 2
        arg, k = self.read_bracket(j)
        if name == "atan":
            if k >= len(t) or t[k] != "/":
                self.fail(k, "ATAN without '/[...]' after its first argument", "ATAN[y]/[x]")
            if k + 1 >= len(t) or t[k + 1] != "[":
                self.fail(k + 1, "ATAN's second argument is not in brackets", "ATAN[y]/[x]")
            arg2, k = self.read_bracket(k + 1)
            a1, a2 = _as_closure(arg), _as_closure(arg2)
            return (lambda env: math.degrees(math.atan2(a1(env), a2(env)))), k
        fn = UNARY[name]
        a = _as_closure(arg)
        if isinstance(arg, float):
            return fn(arg, col), k
        return (lambda env: fn(a(env), col)), k

    # --- parameter references ------------------------------------------------------------------------
    def read_ref(self, i):
        """What follows a '#' at ``text[i - 1]``: (closure giving the parameter's value, next index)."""
        index, j, name = self.read_index(i)
        col = self.col(i - 1)
        if name is not None:
            return (lambda env: env.named(name, col)), j
        if isinstance(index, float):
            k = _whole_index(index, col)
            return (lambda env: env.numbered(k, col)), j
        idx = index
        return (lambda env: env.numbered(_whole_index(idx(env), col), col)), j

    def read_index(self, i):
        """After '#': (index constant or closure, next index, name or None for ``#<name>``)."""
        t = self.text
        if i >= len(t):
            self.fail(i - 1, "'#' at the end of the line", "a parameter number, #<name> or #[expression] after '#'")
        ch = t[i]
        if ch == "<":
            end = t.find(">", i + 1)
            if end < 0:
                self.fail(i, "named parameter '#<' without '>'", "#<name>")
            name = t[i + 1:end]
            if not name:
                self.fail(i, "empty parameter name '#<>'", "#<name>")
            return None, end + 1, name
        if ch.isdigit():
            j = i
            while j < len(t) and t[j].isdigit():
                j += 1
            if j < len(t) and t[j] == ".":
                self.fail(j, "parameter number with a decimal point", "a whole parameter number like #12")
            return float(t[i:j]), j, None
        if ch == "#":
            self._deeper(i)
            inner, j = self.read_ref(i + 1)
            self.depth -= 1
            return inner, j, None
        if ch == "[":
            value, j = self.read_bracket(i)
            return value, j, None
        self.fail(i, f"'#' followed by {ch!r}", "a parameter number, #<name> or #[expression] after '#'")


def _whole_index(value, col):
    k = round(value)
    if abs(value - k) > TOLERANCE_EQUAL:
        raise ExprError(col, f"parameter number {value:g} is not a whole number", "a whole parameter number")
    return int(k)


def _as_closure(v):
    if isinstance(v, float):
        return lambda env: v
    return v


def _run(program, env):
    stack = []
    for fn, item in program:
        if fn is None:
            stack.append(item if item.__class__ is float else item(env))
        else:
            b = stack.pop()
            stack.append(fn(stack.pop(), b, item))
    return stack[0]


def _compiled(program):
    """A postfix expression as a float (all operands constant: folded now) or a closure over its loop, so a
    long chain like ``#1+#1+...`` evaluates without deep recursion."""
    if len(program) == 1:
        return program[0][1]
    if all(fn is not None or item.__class__ is float for fn, item in program):
        return _run(program, None)
    return lambda env: _run(program, env)
