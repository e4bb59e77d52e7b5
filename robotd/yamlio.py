"""YAML loading that remembers the line of every key, so errors can name FILE:LINE: key.path."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from robotd.errors import ConfigError


class _Loader(yaml.SafeLoader):
    """SafeLoader with YAML 1.2 scalars: `1e-08` is a float and only true/false are booleans
    (YAML 1.1 reads `off` as false and `1e-08` as a string, which surprises everyone)."""


_Loader.yaml_implicit_resolvers = {
    first: [(tag, rx) for tag, rx in resolvers
            if tag not in ("tag:yaml.org,2002:bool", "tag:yaml.org,2002:float")]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"),
    list("tTfF"))
_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
                |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
                |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."))

KeyPath = tuple[str | int, ...]


_PLAIN_KEY = re.compile(r"^[A-Za-z0-9_\-()]+$")


def format_path(path: KeyPath) -> str:
    """`joints.l_knee.range`, `model.links[3].mass`; odd keys quoted: `frames['my frame']`."""
    out = ""
    for p in path:
        if isinstance(p, int) or not _PLAIN_KEY.fullmatch(p):
            out += f"[{p!r}]" if isinstance(p, str) else f"[{p}]"
        else:
            out += f".{p}" if out else p
    return out or "(top-level)"


def short(value: Any, limit: int = 60) -> str:
    """A value as the user wrote it, shortened for one error line."""
    text = repr(value) if isinstance(value, str) else yaml.safe_dump(
        value, default_flow_style=True, width=10_000).strip().removesuffix("...").strip()
    return text if len(text) <= limit else text[: limit - 3] + "..."


@dataclass
class Source:
    """A loaded YAML document: its data and the 1-based line of every key path in it."""

    path: Path
    data: Any
    lines: dict[KeyPath, int] = field(default_factory=dict)
    problems: list[str] = field(default_factory=list)
    failed: set[KeyPath] = field(default_factory=set)  # key paths that already have a problem

    def line(self, path: KeyPath) -> int:
        for n in range(len(path), -1, -1):
            if path[:n] in self.lines:
                return self.lines[path[:n]]
        return 1

    def problem(self, path: KeyPath, message: str, got: Any = ..., expected: str = "") -> None:
        detail = []
        if got is not ...:
            detail.append(f"got {short(got)}")
        if expected:
            detail.append(f"expected {expected}")
        tail = f" ({', '.join(detail)})" if detail else ""
        self.failed.add(path)
        self.problems.append(f"{self.path}:{self.line(path)}: {format_path(path)}: {message}{tail}")

    def has_problem(self, path: KeyPath) -> bool:
        """True when `path` or a key below it already has a problem (to avoid follow-on lines)."""
        n = len(path)
        return any(p[:n] == path for p in self.failed)

    def raise_if_problems(self) -> None:
        if self.problems:
            raise ConfigError(self.problems)


def _walk(node: yaml.Node, path: KeyPath, src: Source) -> None:
    if isinstance(node, yaml.MappingNode):
        seen: dict[Any, int] = {}
        for knode, vnode in node.value:
            key = knode.value if isinstance(knode, yaml.ScalarNode) else str(knode.value)
            if key == "<<":
                continue
            line = knode.start_mark.line + 1
            if key in seen:
                src.lines.setdefault(path + (key,), line)
                src.problem(path + (key,), f"duplicate key (first at line {seen[key]})")
                src.lines[path + (key,)] = line
            seen[key] = line
            src.lines[path + (key,)] = line
            _walk(vnode, path + (key,), src)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            src.lines[path + (i,)] = item.start_mark.line + 1
            _walk(item, path + (i,), src)


def load_yaml(path: str | Path) -> Source:
    """Read a YAML file. A missing file or a syntax error is a ConfigError with FILE:LINE."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"{p}: file not found") from None
    except (IsADirectoryError, PermissionError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read ({exc.__class__.__name__}: {exc})") from None
    src = Source(p, None)
    try:
        loader = _Loader(text)
        try:
            node = loader.get_single_node()
            data = loader.construct_document(node) if node is not None else None
        finally:
            loader.dispose()
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        line = mark.line + 1 if mark else 1
        raise ConfigError(f"{p}:{line}: YAML syntax error: {exc.problem or exc.context}") from None
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}:1: YAML error: {exc}") from None
    src.data = data
    if node is not None:
        src.lines[()] = node.start_mark.line + 1
        _walk(node, (), src)
    return src
