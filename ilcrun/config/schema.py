"""A small declarative schema: validation with key paths and file:line, defaults, JSON Schema.

Nodes:

* :class:`Field` - a scalar or list value with type, default, range and choices;
* :class:`Section` - a mapping of named nodes; unknown keys are rejected with a
  "did you mean" suggestion;
* :class:`Tagged` - a mapping whose ``tag`` key (e.g. ``law``, ``kind``) selects
  one of several sections, so each variant accepts exactly its own keys.

Validation reports every mistake at once: a node validates its keys and items in a
scope of its :class:`Context` (:meth:`Context.collecting`) that gathers their errors and
goes on with the next one, then raises them together as one
:class:`~ilcrun.errors.ConfigErrors` (one line each: key path, file:line); the node
around it gathers those in turn. A node returns a complete value or raises.
"""

from __future__ import annotations

import difflib
import math
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

from ilcrun.errors import ConfigError, ConfigErrors

REQUIRED = object()

_TYPE_NAMES = {"float": "a number", "int": "an integer", "bool": "true or false", "str": "a string",
               "floats": "a list of numbers", "strs": "a list of strings", "any": "a value",
               "float_or_str": "a number or a string"}


def _path_str(path: tuple) -> str:
    out = ""
    for p in path:
        if not isinstance(p, int) and not str(p).isprintable():
            p = repr(str(p))
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or "(top level)"


class Context:
    """Where values came from: key path -> "file:line", with a fallback source."""

    def __init__(self, lines: dict | None = None, source: str = "<config>"):
        self.lines = lines or {}
        self.source = source
        #: the errors gathered so far in the open scope (see :meth:`collecting`)
        self.errors: list = []
        self._scopes = 0

    @contextmanager
    def collecting(self):
        """A scope that gathers errors: :meth:`attempt` and :meth:`report` inside it add to
        :attr:`errors` and the code goes on; when the scope ends, the errors gathered in it are
        raised together (one :class:`~ilcrun.errors.ConfigErrors`, or the one error). So a node
        that validates in a scope returns a complete value or raises; an enclosing scope's
        :meth:`attempt` gathers what it raises. An error raised outright ends the scope, after
        those gathered before it."""
        mark = len(self.errors)
        self._scopes += 1
        try:
            yield self
        except ConfigError as exc:
            mine = self.errors[mark:] + [exc]
            del self.errors[mark:]
            raise _combined(mine) from None
        finally:
            self._scopes -= 1
        if len(self.errors) > mark:
            mine = self.errors[mark:]
            del self.errors[mark:]
            raise _combined(mine)

    @contextmanager
    def attempt(self):
        """Run one check; inside a :meth:`collecting` scope the ConfigError it raises is gathered
        and the code after the ``with`` goes on (outside one it is raised)."""
        try:
            yield
        except ConfigError as exc:
            self.report(exc)

    def report(self, exc: ConfigError) -> None:
        """Gather ``exc`` (raise it when no scope is open)."""
        if not self._scopes:
            raise exc
        self.errors.append(exc)

    def where(self, path: tuple) -> str:
        p = tuple(path)
        while p not in self.lines and p:
            p = p[:-1]
        return self.lines.get(p, self.source)

    def error(self, path: tuple, message: str) -> ConfigError:
        return ConfigError(f"{_path_str(path)}: {message}", where=self.where(path))


def _combined(errors: list) -> ConfigError:
    return errors[0] if len(errors) == 1 else ConfigErrors(errors)


def _num(x) -> str:
    """A bound or value in a message: integers exactly, floats in short form."""
    return str(x) if isinstance(x, int) else f"{x:g}"


def _show(v) -> str:
    s = repr(v)
    return s if len(s) <= 40 else s[:37] + "..."


@dataclass
class Field:
    type: str  # float | int | bool | str | floats | strs | any | float_or_str
    default: Any = REQUIRED
    doc: str = ""
    min: float | None = None
    max: float | None = None
    exclusive_min: bool = False
    choices: tuple | None = None
    nullable: bool = False
    length: int | None = None  # for lists
    exclusive_max: bool = False
    max_length: int | None = None   # for lists: at most this many items
    min_length: int | None = None   # for lists: at least this many items

    def _scalar(self, v, path, ctx, kind):
        if kind == "float":
            if isinstance(v, bool) or not isinstance(v, (int, float)):
                raise ctx.error(path, f"expected {_TYPE_NAMES['float']}, got {_show(v)}")
            v = float(v)
            if not math.isfinite(v):
                raise ctx.error(path, f"expected a finite number, got {v}")
        elif kind == "int":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or (isinstance(v, float) and not v.is_integer()):
                raise ctx.error(path, f"expected {_TYPE_NAMES['int']}, got {_show(v)}")
            v = int(v)
        elif kind == "bool":
            if not isinstance(v, bool):
                raise ctx.error(path, f"expected {_TYPE_NAMES['bool']}, got {_show(v)}")
        elif kind == "str":
            if not isinstance(v, str):
                raise ctx.error(path, f"expected {_TYPE_NAMES['str']}, got {_show(v)}")
        if kind in ("float", "int"):
            lo_bad = self.min is not None and (v <= self.min if self.exclusive_min else v < self.min)
            hi_bad = self.max is not None and (v >= self.max if self.exclusive_max else v > self.max)
            if lo_bad or hi_bad:
                lo = "" if self.min is None else (f"> {_num(self.min)}" if self.exclusive_min else f">= {_num(self.min)}")
                hi = "" if self.max is None else (f"< {_num(self.max)}" if self.exclusive_max else f"<= {_num(self.max)}")
                rng = " and ".join(s for s in (lo, hi) if s)
                raise ctx.error(path, f"{_num(v)} is out of range (must be {rng})")
        return v

    def validate(self, v, path, ctx):
        if v is None:
            if self.nullable:
                return None
            raise ctx.error(path, f"expected {_TYPE_NAMES[self.type]}, got nothing (null)")
        if self.type == "any":
            return v
        if self.type == "float_or_str":
            if isinstance(v, str):
                return v
            return self._scalar(v, path, ctx, "float")
        if self.type in ("floats", "strs"):
            if not isinstance(v, list):
                raise ctx.error(path, f"expected {_TYPE_NAMES[self.type]}, got {_show(v)}")
            if self.length is not None and len(v) != self.length:
                raise ctx.error(path, f"expected a list of {self.length} values, got {len(v)}")
            if self.max_length is not None and len(v) > self.max_length:
                raise ctx.error(path, f"expected at most {self.max_length} values, got {len(v)}")
            if self.min_length is not None and len(v) < self.min_length:
                many = "one value" if self.min_length == 1 else f"{self.min_length} values"
                raise ctx.error(path, f"expected at least {many}, got {len(v)}")
            kind = "float" if self.type == "floats" else "str"
            out = []
            with ctx.collecting():
                for i, x in enumerate(v):
                    with ctx.attempt():
                        out.append(self._scalar(x, path + (i,), ctx, kind))
        else:
            out = self._scalar(v, path, ctx, self.type)
        if self.choices is not None and out not in self.choices:
            raise ctx.error(path, f"{_show(out)} is not one of {', '.join(map(str, self.choices))}")
        return out

    def json_schema(self):
        base = {"float": {"type": "number"}, "int": {"type": "integer"}, "bool": {"type": "boolean"},
                "str": {"type": "string"}, "floats": {"type": "array", "items": {"type": "number"}},
                "strs": {"type": "array", "items": {"type": "string"}}, "any": {},
                "float_or_str": {"type": ["number", "string"]}}[self.type]
        s = dict(base)
        if self.doc:
            s["description"] = self.doc
        bounds = {}
        if self.min is not None:
            bounds["exclusiveMinimum" if self.exclusive_min else "minimum"] = self.min
        if self.max is not None:
            bounds["exclusiveMaximum" if self.exclusive_max else "maximum"] = self.max
        if self.type in ("floats", "strs"):
            s["items"] = {**s["items"], **bounds}     # a list's range holds for each item
        else:
            s.update(bounds)
        if self.choices is not None:
            s["enum"] = list(self.choices)
        if self.length is not None:
            s["minItems"] = s["maxItems"] = self.length
        if self.max_length is not None:
            s["maxItems"] = self.max_length
        if self.min_length is not None:
            s["minItems"] = self.min_length
        if self.default is not REQUIRED:
            s["default"] = self.default
        if self.nullable and "type" in s:
            s["type"] = [s["type"], "null"] if isinstance(s["type"], str) else s["type"] + ["null"]
        return s


def _unknown(ctx, path, key, known):
    guess = difflib.get_close_matches(str(key), [str(k) for k in known], n=1, cutoff=0.6)
    hint = f" (did you mean '{guess[0]}'?)" if guess else f" (known keys: {', '.join(sorted(map(str, known)))})"
    return ctx.error(path + (key,), f"unknown key {str(key)!r}{hint}")


@dataclass
class Section:
    fields: dict
    doc: str = ""
    default: Any = field(default_factory=dict)  # a missing section resolves from {}

    def validate(self, v, path, ctx):
        if v is None:
            v = {}
        if not isinstance(v, dict):
            raise ctx.error(path, f"expected a mapping of keys, got {_show(v)}")
        out = {}
        with ctx.collecting():
            for k in v:
                if k not in self.fields:
                    ctx.report(_unknown(ctx, path, k, self.fields))
            for name, node in self.fields.items():
                with ctx.attempt():
                    if name in v:
                        out[name] = node.validate(v[name], path + (name,), ctx)
                    elif getattr(node, "default", REQUIRED) is REQUIRED:
                        raise ctx.error(path + (name,), "required key is missing")
                    elif isinstance(node, (Section, Tagged)):
                        out[name] = node.validate(node.default, path + (name,), ctx)
                    else:
                        out[name] = node.default
        return out

    def json_schema(self):
        props = {k: n.json_schema() for k, n in self.fields.items()}
        req = [k for k, n in self.fields.items() if getattr(n, "default", REQUIRED) is REQUIRED]
        s = {"type": "object", "properties": props, "additionalProperties": False}
        if req:
            s["required"] = req
        if self.doc:
            s["description"] = self.doc
        return s


class LazyVariants(dict):
    """A mapping of variant name -> Section whose values are built on first access
    (e.g. a learning law's schema, which means importing the law's module)."""

    def __init__(self, factories: dict):
        super().__init__({k: None for k in factories})
        self._factories = factories

    def __getitem__(self, key):
        v = super().__getitem__(key)
        if v is None:
            v = self._factories[key]()
            super().__setitem__(key, v)
        return v

    def items(self):
        return [(k, self[k]) for k in self]

    def values(self):
        return [self[k] for k in self]


@dataclass
class Tagged:
    tag: str
    variants: dict  # tag value -> Section (without the tag field)
    doc: str = ""
    default: Any = REQUIRED

    def validate(self, v, path, ctx):
        if v is None and self.default is not REQUIRED:
            v = self.default
        if not isinstance(v, dict):
            raise ctx.error(path, f"expected a mapping with a '{self.tag}' key, got {_show(v)}")
        if self.tag not in v:
            raise ctx.error(path + (self.tag,), f"required key is missing (one of {', '.join(self.variants)})")
        t = v[self.tag]
        if not isinstance(t, str) or t not in self.variants:
            guess = difflib.get_close_matches(str(t), list(self.variants), n=1, cutoff=0.5)
            hint = f" (did you mean '{guess[0]}'?)" if guess else ""
            raise ctx.error(path + (self.tag,), f"unknown {self.tag} {_show(t)}{hint}; known: {', '.join(self.variants)}")
        rest = {k: x for k, x in v.items() if k != self.tag}
        with ctx.collecting():
            out = self.variants[t].validate(rest, path, ctx)
        return {self.tag: t, **out}

    def json_schema(self):
        alts = []
        for name, sec in self.variants.items():
            s = sec.json_schema()
            s["properties"] = {self.tag: {"const": name}, **s["properties"]}
            s["required"] = [self.tag] + s.get("required", [])
            alts.append(s)
        out = {"oneOf": alts}
        if self.doc:
            out["description"] = self.doc
        return out


@dataclass
class ListOf:
    item: Any
    doc: str = ""
    default: Any = field(default_factory=list)
    max_length: int | None = None

    def validate(self, v, path, ctx):
        if v is None:
            if self.default is None:      # an optional list: null stays null
                return None
            v = []
        if not isinstance(v, list):
            raise ctx.error(path, f"expected a list, got {_show(v)}")
        if self.max_length is not None and len(v) > self.max_length:
            raise ctx.error(path, f"expected at most {self.max_length} entries, got {len(v)}")
        out = []
        with ctx.collecting():
            for i, x in enumerate(v):
                with ctx.attempt():
                    out.append(self.item.validate(x, path + (i,), ctx))
        return out

    def json_schema(self):
        s = {"type": "array", "items": self.item.json_schema(), "default": []}
        if self.max_length is not None:
            s["maxItems"] = self.max_length
        if self.doc:
            s["description"] = self.doc
        return s


class Optional:
    """A section that may be left out (resolves to None)."""

    def __init__(self, node, doc: str = ""):
        self.node = node
        self.doc = doc
        self.default = None

    def validate(self, v, path, ctx):
        return None if v is None else self.node.validate(v, path, ctx)

    def json_schema(self):
        s = {"anyOf": [self.node.json_schema(), {"type": "null"}], "default": None}
        if self.doc:
            s["description"] = self.doc
        return s
