"""Names: the ``name`` of an experiment, a sweep or a rig profile is a name, never a path.

A name becomes one file or folder name (``runs/NAME.h5``, ``runs/sweeps/NAME``,
``models/NAME.yaml``), so it may not hold a path separator, start with a dot (``.``,
``..`` and hidden files), hold a control character (a line break in a file name) or be
empty. ``--out`` is the only way to choose where a run goes.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from ilcrun.config.schema import Field

#: the longest name in characters (and :data:`MAX_NAME_BYTES` in UTF-8), so that the file
#: names made from it (``NAME.h5``, ``NAME.run.h5.tmp``, ...) stay within a file system's 255 bytes
MAX_NAME_CHARS = 100
MAX_NAME_BYTES = 200
_CONTROL = "\\x00-\\x1f\\x7f-\\x9f\\u2028\\u2029"
#: the rule as a regular expression, shared by this check and the JSON Schema (``pattern``:
#: ECMA-262 and Python read it alike)
NAME_PATTERN = f"^(?!\\.)[^/\\\\{_CONTROL}]+$"
_BAD_CHAR = re.compile(f"[/\\\\{_CONTROL}]")


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be a name (one phrase), or None when it can."""
    if name == "":
        return "a name cannot be empty"
    bad = _BAD_CHAR.search(name)
    if bad:
        c = bad.group()
        if c in "/\\":
            return f"a name cannot hold a path separator ({c!r}): it is not a path (--out chooses one)"
        return f"a name cannot hold a control character ({c!r})"
    if name.startswith("."):
        return "a name cannot start with '.' (., .. and hidden files)"
    if len(name) > MAX_NAME_CHARS or len(name.encode("utf-8", "surrogatepass")) > MAX_NAME_BYTES:
        return f"a name has at most {MAX_NAME_CHARS} characters ({MAX_NAME_BYTES} bytes in UTF-8)"
    return None


def _show(name: str) -> str:
    s = repr(name)
    return s if len(s) <= 40 else s[:37] + "..."


@dataclass
class Name(Field):
    """A schema field holding a name (:func:`name_problem`); JSON Schema gets its ``pattern``."""

    type: str = "str"

    def validate(self, v, path, ctx):
        v = super().validate(v, path, ctx)
        if v is not None:
            problem = name_problem(v)
            if problem:
                raise ctx.error(path, f"{_show(v)}: {problem}")
        return v

    def json_schema(self):
        s = super().json_schema()
        s.update(pattern=NAME_PATTERN, minLength=1, maxLength=MAX_NAME_CHARS)
        return s


def default_name(stem: str, ctx, path: tuple = ("name",)) -> str:
    """The name a file's stem gives when the file sets none; refused like a name that is set."""
    problem = name_problem(stem)
    if problem:
        raise ctx.error(path, f"the file name gives no usable name ({_show(stem)}: {problem}); set '{path[-1]}:'")
    return stem
