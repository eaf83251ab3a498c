"""YAML reading that remembers where every key came from (file:line), within fixed bounds.

Every YAML text ilcrun reads - configs, rig profiles, sweep specs, model files, ``--set``
values and the texts stored in run files - goes through this module, and so through its
limits. Each limit, when exceeded, is a :class:`~ilcrun.errors.ConfigError` (exit 2) that
names the limit and the file:line:

* :data:`MAX_CHARS` - the size of the text; a file is read no further than this, so
  ``/dev/zero`` or a 100 MB file is refused at once instead of filling memory;
* :data:`MAX_DEPTH` - how deep mappings and lists nest, counted after aliases are expanded
  (the composer and the conversion below recurse once per level);
* :data:`MAX_ALIAS_VALUES` - how many values aliases add by repeating anchored ones, so an
  alias bomb ("billion laughs") is refused before it is expanded;
* an alias used inside the value of its own anchor (``x: &r [*r]``) never resolves and is
  refused as self-referencing.

The shipped files are a few KB and nest at most five levels: the limits are far above
anything a config, profile or spec needs, and far below what takes a noticeable time to read.
"""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from ilcrun.errors import ConfigError

#: characters of YAML text read at most (64 Ki, ten times the largest shipped rig profile). The
#: pure-Python parser reads 0.1-0.3 MB/s (ten times less on a loaded machine), so the largest
#: text accepted takes under a second, and seconds at worst.
MAX_CHARS = 64 * 1024
#: levels of mappings and lists inside each other, with aliases expanded (the top-level mapping
#: is level 1; the values in the innermost level add none)
MAX_DEPTH = 64
#: values that aliases may add by repeating anchored ones (each alias adds its anchor's values)
MAX_ALIAS_VALUES = 10_000


class _Limit(Exception):
    """A bound of this module exceeded at a YAML mark (turned into a ConfigError with file:line)."""

    def __init__(self, message: str, mark):
        super().__init__(message)
        self.message, self.mark = message, mark


class _Bounded:
    """Composer bounds on nesting depth, alias expansion and self-reference.

    PyYAML's composer builds a graph in which an alias is the anchored node itself: a bomb
    is cheap to compose and explodes only when walked, and a self-reference is a cycle.
    Here each composed node's expanded size and height are kept, so every alias is charged
    what it expands to, and its depth, before anything walks it."""

    def fetch_flow_collection_start(self, token_class):
        # the scanner keeps a possible simple key per open bracket and rechecks them all at
        # every token: refused here, a line of brackets would take quadratic time to reach
        # the composer's depth check
        if self.flow_level >= MAX_DEPTH:
            raise _Limit(f"nested deeper than the YAML nesting limit of {MAX_DEPTH} levels", self.get_mark())
        super().fetch_flow_collection_start(token_class)

    def compose_document(self):
        self._depth, self._alias_values, self._open, self._size = 0, 0, set(), {}
        try:
            return super().compose_document()
        finally:
            self._size = {}

    def compose_node(self, parent, index):
        event = self.peek_event()
        if isinstance(event, yaml.AliasEvent):
            if event.anchor in self._open:
                raise _Limit(f"self-referencing alias: '*{event.anchor}' is used inside the value of "
                             f"its own anchor '&{event.anchor}', which never resolves", event.start_mark)
            target = self.anchors.get(event.anchor)
            if target is not None:
                size, height = self._size[id(target)]
                self._alias_values += size
                if self._alias_values > MAX_ALIAS_VALUES:
                    raise _Limit(f"aliases expand to more than the YAML alias limit of {MAX_ALIAS_VALUES} "
                                 "repeated values (an alias bomb?)", event.start_mark)
                if self._depth + height > MAX_DEPTH:
                    raise _Limit(f"'*{event.anchor}' nests deeper than the YAML nesting limit of "
                                 f"{MAX_DEPTH} levels", event.start_mark)
            return super().compose_node(parent, index)
        if self._depth >= MAX_DEPTH and not isinstance(event, yaml.ScalarEvent):
            raise _Limit(f"nested deeper than the YAML nesting limit of {MAX_DEPTH} levels", event.start_mark)
        self._depth += 1
        if event.anchor is not None:
            self._open.add(event.anchor)
        try:
            node = super().compose_node(parent, index)
        finally:
            self._depth -= 1
            self._open.discard(event.anchor)
        if isinstance(node, yaml.ScalarNode):
            self._size[id(node)] = (1, 0)
        else:
            kids = [n for pair in node.value for n in pair] if isinstance(node, yaml.MappingNode) else node.value
            sizes = [self._size[id(k)] for k in kids]
            self._size[id(node)] = (1 + sum(s for s, _ in sizes), 1 + max((h for _, h in sizes), default=0))
        return node


class StoredLoader(_Bounded, yaml.SafeLoader):
    """The safe loader, bounded: for texts ilcrun wrote with ``yaml.safe_dump`` (the configs
    stored in run files), read back with the resolver that dump quoted its strings for."""


class Loader(_Bounded, yaml.SafeLoader):
    """The safe loader, bounded, reading numbers in exponent notation as YAML 1.2 does.

    YAML 1.1 (PyYAML) reads ``1e-2`` and ``1.67e8`` as text: its floats need a dot and a
    signed exponent. Everyone writes them without, so here any decimal mantissa with an
    exponent is a float."""

Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _where(source: str, node) -> str:
    return f"{source}:{node.start_mark.line + 1}"


_PLAIN_TAGS = {yaml.MappingNode: "tag:yaml.org,2002:map", yaml.SequenceNode: "tag:yaml.org,2002:seq"}


def _to_python(node, source: str, path: tuple, lines: dict, constructor):
    lines[path] = _where(source, node)
    plain = _PLAIN_TAGS.get(type(node))
    if plain is not None and node.tag != plain:
        # a tag on a mapping or list would be ignored here: refused, like the safe loader refuses it on a value
        raise ConfigError(f"unsupported YAML tag {node.tag.replace('tag:yaml.org,2002:', '!!')} "
                          "(only plain mappings, lists and values are read)", where=_where(source, node))
    if isinstance(node, yaml.MappingNode):
        out = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise ConfigError("mapping keys must be plain names", where=_where(source, knode))
            key = _scalar(knode, source, constructor)
            if not isinstance(key, str):
                key = str(key)
            if key in out:
                raise ConfigError(f"key '{'.'.join(path + (key,))}' is given twice", where=_where(source, knode))
            out[key] = _to_python(vnode, source, path + (key,), lines, constructor)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_python(v, source, path + (i,), lines, constructor) for i, v in enumerate(node.value)]
    return _scalar(node, source, constructor)


def _scalar(node, source: str, constructor):
    try:
        return constructor.construct_object(node, deep=True)
    except (ValueError, ArithmeticError, LookupError, AttributeError, TypeError) as exc:
        # a scalar its tag cannot hold: an integer of more digits than Python converts
        # (sys.get_int_max_str_digits), a timestamp such as 2024-13-45, an explicit tag on
        # text it does not fit (!!int "", !!bool maybe, !!timestamp 2020): the safe
        # constructor's own exceptions, each about this one value
        tag = node.tag.replace("tag:yaml.org,2002:", "!!")
        why = f" ({exc})" if isinstance(exc, (ValueError, ArithmeticError)) else ""
        raise ConfigError(f"cannot read the value {_short(node.value)} as {tag}{why}".splitlines()[0],
                          where=_where(source, node)) from None


def _short(text) -> str:
    s = repr(str(text))
    return s if len(s) <= 40 else s[:37] + "..."


def _too_long(source: str) -> ConfigError:
    return ConfigError(f"larger than the YAML size limit of {MAX_CHARS} characters", where=source)


def parse_yaml(text: str, source: str, loader=Loader) -> tuple[object, dict]:
    """Parse YAML text within the module's limits; return (value, lines) where ``lines``
    maps key paths to file:line. ``loader`` is :class:`Loader` (text people write) or
    :class:`StoredLoader` (text ``yaml.safe_dump`` wrote)."""
    if len(text) > MAX_CHARS:
        raise _too_long(source)
    try:
        parser = loader(text)
        try:
            node = parser.get_single_node()
            lines: dict = {}
            if node is None:
                return None, {(): f"{source}:1"}
            return _to_python(node, source, (), lines, parser), lines
        finally:
            parser.dispose()
    except _Limit as exc:
        raise ConfigError(exc.message, where=f"{source}:{exc.mark.line + 1}") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}" if mark else source
        problem = (exc.problem or exc.context or "malformed YAML").strip()
        raise ConfigError(f"malformed YAML: {problem}", where=where) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {exc}".splitlines()[0], where=source) from None


def load_text(text: str, source: str):
    """The value of a YAML text people write (a rig profile stored in a run file), bounded."""
    return parse_yaml(text, source)[0]


def load_stored(text: str, source: str):
    """The value of a YAML text ilcrun wrote with ``yaml.safe_dump`` (the config stored in a
    run file), bounded, read with the resolver the dump was written for."""
    return parse_yaml(text, source, StoredLoader)[0]


def _is_hdf5(p: Path) -> bool:
    try:
        with open(p, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def read_text(path) -> str:
    """The text of a YAML file, read no further than :data:`MAX_CHARS` (a larger file, or an
    endless one such as ``/dev/zero``, raises ConfigError). Other errors are the OSError or
    UnicodeDecodeError of reading it."""
    with open(path, encoding="utf-8") as fh:
        text = fh.read(MAX_CHARS + 1)
    if len(text) > MAX_CHARS:
        raise _too_long(str(path))
    return text


def read_yaml(path) -> tuple[object, dict, str]:
    """Read a YAML file; return (value, lines, source-name). Missing/unreadable files raise ConfigError."""
    p = Path(path)
    try:
        text = read_text(p)
    except FileNotFoundError:
        raise ConfigError(f"file not found: {p}") from None
    except IsADirectoryError:
        raise ConfigError(f"expected a YAML file, got a directory: {p}") from None
    except UnicodeDecodeError as exc:
        if _is_hdf5(p):
            raise ConfigError(f"{p} is an HDF5 run file, not a YAML file "
                              f"('ilcrun inspect {p} --config' prints the config it ran)") from None
        raise ConfigError(f"cannot read {p}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ConfigError(f"cannot read {p}: {exc}") from None
    value, lines = parse_yaml(text, str(path))
    return value, lines, str(path)
