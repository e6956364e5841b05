"""Reading files a user names, in bounded time and memory, with one-line errors.

- :func:`check_regular_file`: the path names a regular file no larger than a cap. The type is
  checked with ``os.stat`` before anything opens it, so a FIFO never blocks and ``/dev/zero`` (or
  a symlink to it) is never read; use it before handing a path to a library (an image decoder).
- :func:`read_bytes_capped` / :func:`read_text_capped`: the same checks, then at most the cap is
  read (also when the file grows meanwhile or reports no size); text must be UTF-8.
- :func:`safe_yaml_load`: ``yaml.safe_load`` that refuses documents whose aliases expand to more
  than a bounded number of nodes (a "billion laughs" alias bomb), recursive aliases and nesting
  too deep, and names the line and column of a syntax error.

Every problem raises ``error``, the caller's own error class (a
:class:`~vlmexplore.core.errors.UserError` such as ``ConfigError`` or ``WorldError``, so that the
user gets one line; ``ValueError`` when none is named), with a message that starts with ``what`` (for example ``"config file x.yaml"``) and never
echoes file contents.
"""

from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

from vlmexplore.util.text import clip, shorten

YAML_MAX_NODES = 100_000  # nodes after alias expansion (a config has a few hundred)
YAML_MAX_DEPTH = 100  # nesting levels
_Loader: Any = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when built with it (faster, same rules)


def _size(n: int) -> str:
    return f"{n / 1e6:.1f} MB" if n >= 1e6 else f"{n / 1e3:.1f} kB" if n >= 1e3 else f"{n} bytes"


def check_regular_file(path: str | os.PathLike[str], max_bytes: int, what: str,
                       error: type[Exception] = ValueError) -> os.stat_result:
    """The ``os.stat`` of ``path`` (symlinks followed) when it is a regular file of at most
    ``max_bytes``; otherwise ``error`` with a one-line reason."""
    shown = clip(str(path), 100)
    try:
        st = os.stat(path)
    except FileNotFoundError:
        raise error(f"{what} not found: {shown}") from None
    except PermissionError:
        raise error(f"{what} {shown}: permission denied") from None
    except (OSError, ValueError) as exc:  # a loop of symlinks, a name too long, a NUL byte
        reason = exc.strerror if isinstance(exc, OSError) and exc.strerror else "not a usable path"
        raise error(f"{what} {shown}: {reason}") from None
    if stat.S_ISDIR(st.st_mode):
        raise error(f"{what} {shown} is a folder; give the path of a file")
    if not stat.S_ISREG(st.st_mode):
        raise error(f"{what} {shown} is not a regular file (a device, pipe or socket)")
    if st.st_size > max_bytes:
        raise error(f"{what} {shown} is {_size(st.st_size)}; the limit is {_size(max_bytes)}")
    return st


def read_bytes_capped(path: str | os.PathLike[str], max_bytes: int, what: str,
                      error: type[Exception] = ValueError) -> bytes:
    """The bytes of regular file ``path``, at most ``max_bytes`` of them (else ``error``)."""
    check_regular_file(path, max_bytes, what, error)
    shown = clip(str(path), 100)
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0)
    try:
        fd = os.open(path, flags)
    except OSError as exc:
        raise error(f"{what} {shown}: {exc.strerror or 'cannot open it'}") from None
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fh.fileno()).st_mode):  # replaced between the stat and the open
            raise error(f"{what} {shown} is not a regular file (a device, pipe or socket)")
        try:
            data = fh.read(max_bytes + 1)
        except OSError as exc:
            raise error(f"{what} {shown}: {exc.strerror or 'cannot read it'}") from None
    if len(data) > max_bytes:
        raise error(f"{what} {shown} is larger than the limit of {_size(max_bytes)}")
    return data


def read_text_capped(path: str | os.PathLike[str], max_bytes: int, what: str,
                     error: type[Exception] = ValueError) -> str:
    """The UTF-8 text of regular file ``path`` (a leading byte-order mark dropped), at most
    ``max_bytes`` bytes (else ``error``)."""
    data = read_bytes_capped(path, max_bytes, what, error)
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise error(f"{what} {clip(str(Path(path)), 100)} is not UTF-8 text "
                    f"(byte 0x{data[exc.start]:02x} at offset {exc.start})") from None


def _children(node: yaml.Node) -> list[yaml.Node]:
    if isinstance(node, yaml.SequenceNode):
        return list(node.value)
    if isinstance(node, yaml.MappingNode):
        return [n for pair in node.value for n in pair]
    return []


def _check_expansion(root: yaml.Node, what: str, max_nodes: int, error: type[Exception]) -> None:
    """Count the nodes ``root`` stands for once every alias is expanded, without expanding them:
    each distinct node is visited once and its expanded size remembered."""
    sizes: dict[int, int] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, bool, int]] = [(root, False, 0)]
    while stack:
        node, done, depth = stack.pop()
        key = id(node)
        if done:
            on_path.discard(key)
            total = 1 + sum(sizes[id(c)] for c in _children(node))
            if total > max_nodes:
                raise error(f"{what} holds more than {max_nodes} values once its aliases are expanded")
            sizes[key] = total
            continue
        if key in sizes:
            continue
        if key in on_path:
            raise error(f"{what} holds an alias inside itself (a recursive structure)")
        if depth > YAML_MAX_DEPTH:
            raise error(f"{what} is nested more than {YAML_MAX_DEPTH} levels deep")
        on_path.add(key)
        stack.append((node, True, depth))
        for child in _children(node):
            if id(child) in on_path:
                raise error(f"{what} holds an alias inside itself (a recursive structure)")
            if id(child) not in sizes:
                stack.append((child, False, depth + 1))


def safe_yaml_load(text: str, what: str, max_nodes: int = YAML_MAX_NODES,
                   error: type[Exception] = ValueError) -> Any:
    """``yaml.safe_load(text)``, refusing alias bombs, recursive aliases and deep nesting; a syntax
    error names its line and column. ``None`` for an empty document."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        _check_expansion(node, what, max_nodes, error)
        try:
            return loader.construct_document(node)
        except ValueError:  # an integer beyond Python's 4300-digit conversion limit
            raise error(f"{what} holds a number too long to read") from None
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise error(f"{what} is not valid YAML: {shorten(exc.problem or exc.context or 'syntax error', 80)}"
                    f"{where}") from None
    except yaml.YAMLError as exc:
        raise error(f"{what} is not valid YAML: {shorten(str(exc) or 'error', 80)}") from None
    except RecursionError:
        raise error(f"{what} is nested too deeply") from None
    finally:
        loader.dispose()
