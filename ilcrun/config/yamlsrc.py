"""YAML reading that remembers where every key came from (file:line)."""

from __future__ import annotations

import re
from pathlib import Path

import yaml

from ilcrun.errors import ConfigError


class Loader(yaml.SafeLoader):
    """The safe loader, reading numbers in exponent notation as YAML 1.2 does.

    YAML 1.1 (PyYAML) reads ``1e-2`` and ``1.67e8`` as text: its floats need a dot and a
    signed exponent. Everyone writes them without, so here any decimal mantissa with an
    exponent is a float."""


Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*(?:\.[0-9_]*)?|\.[0-9_]+)[eE][-+]?[0-9]+$"),
    list("-+0123456789."))


def _where(source: str, node) -> str:
    return f"{source}:{node.start_mark.line + 1}"


def _to_python(node, source: str, path: tuple, lines: dict, constructor):
    lines[path] = _where(source, node)
    if isinstance(node, yaml.MappingNode):
        out = {}
        for knode, vnode in node.value:
            if not isinstance(knode, yaml.ScalarNode):
                raise ConfigError("mapping keys must be plain names", where=_where(source, knode))
            key = constructor.construct_object(knode)
            if not isinstance(key, str):
                key = str(key)
            if key in out:
                raise ConfigError(f"key '{'.'.join(path + (key,))}' is given twice", where=_where(source, knode))
            out[key] = _to_python(vnode, source, path + (key,), lines, constructor)
        return out
    if isinstance(node, yaml.SequenceNode):
        return [_to_python(v, source, path + (i,), lines, constructor) for i, v in enumerate(node.value)]
    return constructor.construct_object(node, deep=True)


def parse_yaml(text: str, source: str) -> tuple[object, dict]:
    """Parse YAML text; return (value, lines) where ``lines`` maps key paths to file:line."""
    try:
        loader = Loader(text)
        try:
            node = loader.get_single_node()
            lines: dict = {}
            if node is None:
                return None, {(): f"{source}:1"}
            return _to_python(node, source, (), lines, loader), lines
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"{source}:{mark.line + 1}" if mark else source
        problem = (exc.problem or exc.context or "malformed YAML").strip()
        raise ConfigError(f"malformed YAML: {problem}", where=where) from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"malformed YAML: {exc}".splitlines()[0], where=source) from None


def _is_hdf5(p: Path) -> bool:
    try:
        with open(p, "rb") as fh:
            return fh.read(8) == b"\x89HDF\r\n\x1a\n"
    except OSError:
        return False


def read_yaml(path) -> tuple[object, dict, str]:
    """Read a YAML file; return (value, lines, source-name). Missing/unreadable files raise ConfigError."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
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
