"""YAML reading that refuses what PyYAML silently accepts.

PyYAML keeps the last of two equal keys in a mapping; a problem file with a
duplicated key is almost always a mistake (an edited copy of a block), so the
node tree is walked before construction and duplicates are reported with
their key path.

The walk visits each node once, however many aliases name it, and counts the
nodes the document *expands* to (an alias counts its whole anchored node at
every use, computed from memoised sizes, never by expanding).  A document that
expands to more than :data:`MAX_EXPANDED_NODES` nodes is refused: ten nested
levels of ten aliases ("billion laughs") would otherwise make every later
step (validation, hashing, copies) walk 10^10 values.  The bundled files have
at most a few hundred nodes.

Numbers follow YAML 1.2 as well as PyYAML's YAML 1.1: ``5.7e1`` and ``1e3``
are floats (YAML 1.1 wants a dot and a signed exponent and reads them as
strings).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError, format_path

MAX_EXPANDED_NODES = 100_000
"""Most YAML nodes a problem or study file may expand to (aliases counted at every use)."""


class _Loader(yaml.SafeLoader):
    """SafeLoader without YAML 1.1's surprises (``on``/``off`` stay strings)."""


# YAML 1.1 reads `yes`, `no`, `on`, `off` as booleans; a user writing
# `flexion: on` should get a type error, not `True`, so only true/false are booleans.
_Loader.yaml_implicit_resolvers = {
    k: [(tag, rx) for tag, rx in v if tag != "tag:yaml.org,2002:bool"]
    for k, v in yaml.SafeLoader.yaml_implicit_resolvers.copy().items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool",
    re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)
# YAML 1.2 core-schema floats that YAML 1.1 reads as strings: an exponent without a dot or
# without a sign (5.7e1, 1e3, 2.5E-3 stays a float either way).  Tried after the int resolver,
# so 57 stays an int.
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)[eE][-+]?[0-9]+$"),
    list("-+.0123456789"),
)


def _check_nodes(root: yaml.Node) -> int:
    """Refuse duplicate keys, non-scalar keys and recursive aliases; return the expanded node count.

    Each node is checked once (by identity): an alias names the same node object, so a node
    reached again is already known, with its memoised expanded size.
    """
    size: dict[int, int] = {}  # id(node) -> nodes it expands to, once checked
    visiting: set[int] = set()  # the current path, for recursive aliases

    def walk(node: yaml.Node, loc: tuple) -> int:
        key = id(node)
        if key in size:
            return size[key]
        if key in visiting:
            raise ConfigError(format_path(loc), "recursive YAML alias")
        total = 1
        if isinstance(node, yaml.MappingNode):
            visiting.add(key)
            seen: set = set()
            for key_node, value_node in node.value:
                if not isinstance(key_node, yaml.ScalarNode):
                    line = key_node.start_mark.line + 1
                    raise ConfigError(format_path(loc), f"mapping keys must be plain names (line {line})")
                name = str(key_node.value)
                if (key_node.tag, key_node.value) in seen:
                    line = key_node.start_mark.line + 1
                    raise ConfigError(format_path(loc + (name,)), f"duplicate key (line {line})")
                seen.add((key_node.tag, key_node.value))
                total += 1 + walk(value_node, loc + (name,))
                if total > MAX_EXPANDED_NODES:
                    break
            visiting.discard(key)
        elif isinstance(node, yaml.SequenceNode):
            visiting.add(key)
            for i, item in enumerate(node.value):
                total += walk(item, loc + (i,))
                if total > MAX_EXPANDED_NODES:
                    break
            visiting.discard(key)
        size[key] = total
        return total

    return walk(root, ())


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text, rejecting duplicate keys.

    Raises
    ------
    ConfigError
        On a syntax error or a duplicate key.
    """
    try:
        node = yaml.compose(text, Loader=_Loader)
        if node is None:
            return None
        n_nodes = _check_nodes(node)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("", f"{source}: invalid YAML{where}: {problem}") from None
    except RecursionError:
        raise ConfigError("", f"{source}: invalid YAML: nested too deeply") from None
    if n_nodes > MAX_EXPANDED_NODES:
        raise ConfigError(
            "",
            f"{source}: expands to more than {MAX_EXPANDED_NODES} YAML nodes (nested "
            "aliases?); a problem or study file may have at most that many",
        )
    loader = _Loader(text)
    try:
        return loader.get_single_data()
    except RecursionError:
        raise ConfigError("", f"{source}: invalid YAML: nested too deeply") from None
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file (see :func:`parse_yaml`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"{p}: no such file") from None
    except IsADirectoryError:
        raise ConfigError("", f"{p}: cannot read: it is a directory, not a file") from None
    except (PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"{p}: cannot read ({exc.__class__.__name__})") from None
    return parse_yaml(text, str(p))
