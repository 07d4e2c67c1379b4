"""The C side of the mapping: which ``np.*`` calls exist in C, C's operators and names.

Kept apart from both the analysis (which refuses an ``np`` function or operator that has no
entry here) and the emission (which writes the entries), so that the subset and its C form
are one table.  Precedences are C's (higher binds tighter); the emitter parenthesises by them
so that the grouping of every Python operation is kept exactly.
"""

from __future__ import annotations

import ast

__all__ = ["ARITH", "CMP", "C_RESERVED", "HELPERS", "MATH", "PREC", "PRIMARY", "cname"]

#: numpy name -> C99 <math.h> function (double); float mode appends "f"
MATH = {"sin": "sin", "cos": "cos", "tan": "tan", "arctan2": "atan2", "arctan": "atan", "sqrt": "sqrt",
        "exp": "exp", "log": "log", "tanh": "tanh", "floor": "floor", "abs": "fabs"}
#: numpy name -> helper emitted at the top of the file (NumPy's NaN semantics)
HELPERS = {"sign": "mip_sign", "minimum": "mip_min", "maximum": "mip_max"}
#: names a kernel may use that C reserves (or <math.h> defines): emitted with a trailing "_"
C_RESERVED = {
    "auto", "break", "case", "char", "const", "continue", "default", "do", "double", "else", "enum",
    "extern", "float", "for", "goto", "if", "inline", "int", "long", "register", "restrict", "return",
    "short", "signed", "sizeof", "static", "struct", "switch", "typedef", "union", "unsigned", "void",
    "volatile", "while", "main", "errno", "isfinite", "isnan", "signbit", "fmin", "fmax",
} | set(MATH.values())
#: C operator precedence of the arithmetic operators (higher binds tighter)
PREC = {ast.Add: 12, ast.Sub: 12, ast.Mult: 13, ast.Div: 13}
#: the arithmetic operators in C
ARITH = {ast.Add: "+", ast.Sub: "-", ast.Mult: "*", ast.Div: "/"}
#: comparison -> (C operator, precedence)
CMP = {ast.Lt: ("<", 10), ast.LtE: ("<=", 10), ast.Gt: (">", 10), ast.GtE: (">=", 10), ast.Eq: ("==", 9),
       ast.NotEq: ("!=", 9)}
#: precedence of a primary expression (name, literal, call, subscript): never parenthesised
PRIMARY = 16


def cname(name: str) -> str:
    """The C name of a kernel name."""
    return name + "_" if name in C_RESERVED else name
