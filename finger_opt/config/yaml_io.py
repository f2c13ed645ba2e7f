"""YAML reading that refuses what PyYAML silently accepts.

PyYAML keeps the last of two equal keys in a mapping; a problem file with a
duplicated key is almost always a mistake (an edited copy of a block), so the
node tree is walked before construction and duplicates are reported with
their key path.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import yaml

from ..errors import ConfigError, format_path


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
    __import__("re").compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"),
)


def _check_duplicates(node: yaml.Node, loc: tuple, visiting: set | None = None) -> None:
    visiting = set() if visiting is None else visiting
    if id(node) in visiting:
        raise ConfigError(format_path(loc), "recursive YAML alias")
    if isinstance(node, yaml.MappingNode):
        visiting.add(id(node))
        seen: set = set()
        for key_node, value_node in node.value:
            if not isinstance(key_node, yaml.ScalarNode):
                line = key_node.start_mark.line + 1
                raise ConfigError(format_path(loc), f"mapping keys must be plain names (line {line})")
            key = (key_node.tag, key_node.value)
            name = str(key_node.value)
            if key in seen:
                line = key_node.start_mark.line + 1
                raise ConfigError(format_path(loc + (name,)), f"duplicate key (line {line})")
            seen.add(key)
            _check_duplicates(value_node, loc + (name,), visiting)
        visiting.discard(id(node))
    elif isinstance(node, yaml.SequenceNode):
        visiting.add(id(node))
        for i, item in enumerate(node.value):
            _check_duplicates(item, loc + (i,), visiting)
        visiting.discard(id(node))


def parse_yaml(text: str, source: str = "<string>") -> Any:
    """Parse YAML text, rejecting duplicate keys.

    Raises
    ------
    ConfigError
        On a syntax error or a duplicate key.
    """
    try:
        node = yaml.compose(text, Loader=_Loader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigError("", f"{source}: invalid YAML{where}: {problem}") from None
    if node is None:
        return None
    _check_duplicates(node, ())
    loader = _Loader(text)
    try:
        return loader.get_single_data()
    finally:
        loader.dispose()


def load_yaml(path: str | Path) -> Any:
    """Read and parse a YAML file (see :func:`parse_yaml`)."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError("", f"{p}: no such file") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError("", f"{p}: cannot read ({exc.__class__.__name__})") from None
    return parse_yaml(text, str(p))
