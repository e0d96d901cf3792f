"""Reading user text files and YAML defensively: regular files only, size limits, encodings
detected and reported, YAML alias expansion and nesting bounded, reprs in messages truncated.

Every function here raises :class:`InputError` (a ``ValueError``) with a one-line message that names the
file (and line) and says how to fix it. The engine reports an ``InputError`` raised anywhere (while a
pipeline is read, or by a stage reading its bundle) as an input error: exit code 2, one line, no
traceback. Core modules that read user files derive their own errors from it (``BundleError``,
``MocapFormatError``).

Only the standard library and PyYAML are used (this module is imported by the engine and by core
readers alike).
"""
from __future__ import annotations

import os
import stat
from pathlib import Path
from typing import Any

import yaml

__all__ = ["InputError", "TextInputError", "read_text", "decode_text", "check_yaml_tree", "compose_yaml",
           "construct_yaml", "load_yaml", "load_yaml_file", "require_regular_file", "short", "MAX_YAML_NODES",
           "MAX_YAML_CHARS", "MAX_YAML_DEPTH"]

#: expanded node count (aliases counted every time they are used) above which a YAML document is refused
MAX_YAML_NODES = 200_000
#: expanded scalar characters above which a YAML document is refused
MAX_YAML_CHARS = 20_000_000
#: nesting depth above which a YAML document is refused
MAX_YAML_DEPTH = 100


class InputError(ValueError):
    """Bad user input (a file, a parameter value, a command-line argument); the message names the
    place and the fix. Reported with exit code 2 and without a traceback."""

    input_error = True


class TextInputError(InputError):
    """An :class:`InputError` with its parts: ``path``, ``line`` (1-based or None), ``message``, ``fix``."""

    def __init__(self, path: str | os.PathLike | None, line: int | None, message: str, fix: str = ""):
        self.path = None if path is None else str(path)
        self.line, self.message, self.fix = line, message, fix
        where = (self.path or "<input>") + (f":{line}" if line is not None else "")
        super().__init__(f"{where}: {message}" + (f"; fix: {fix}" if fix else ""))


def short(value: Any, n: int = 80) -> str:
    """``repr(value)`` cut to at most ``n`` characters (``...`` and the full length when cut).

    Cheap on huge containers: a list or dict is rendered from its first items only.
    """
    if isinstance(value, (list, tuple)) and len(value) > 20:
        head = ", ".join(short(v, n) for v in value[:5])
        s = f"[{head}, ... ({len(value)} items)]"
    elif isinstance(value, dict) and len(value) > 20:
        head = ", ".join(f"{short(k, n)}: {short(v, n)}" for k, v in list(value.items())[:5])
        s = f"{{{head}, ... ({len(value)} keys)}}"
    elif isinstance(value, str) and len(value) > 4 * n:
        s = repr(value[: 2 * n])
    else:
        try:
            s = repr(value)
        except Exception:  # noqa: BLE001 - a repr that fails must not hide the real message
            s = f"<{type(value).__name__}>"
    if isinstance(value, str) and len(value) > n:
        return s[: max(n - 20, 10)] + f"...' ({len(value)} chars)"
    return s if len(s) <= n else s[: n - 3] + "..."


def _line_col(data: bytes, offset: int) -> tuple[int, int]:
    line = data.count(b"\n", 0, offset) + 1
    col = offset - (data.rfind(b"\n", 0, offset) + 1) + 1
    return line, col


def decode_text(data: bytes, path: str | os.PathLike | None, what: str = "file") -> str:
    """Decode UTF-8 (an optional UTF-8 BOM is dropped); anything else is an :class:`InputError` that
    names the encoding found (UTF-16/32, Latin-1, binary) and the offending line."""
    p = None if path is None else str(path)
    if data.startswith(b"\xef\xbb\xbf"):
        data = data[3:]
    for bom, enc in ((b"\xff\xfe\x00\x00", "UTF-32"), (b"\x00\x00\xfe\xff", "UTF-32"),
                     (b"\xff\xfe", "UTF-16"), (b"\xfe\xff", "UTF-16")):
        if data.startswith(bom):
            raise TextInputError(p, None, f"the {what} is {enc}-encoded (byte-order mark {bom.hex()})",
                                 "save it as UTF-8 (e.g. `iconv -f " + enc + " -t UTF-8`)")
    nul = data.find(b"\x00")
    if nul >= 0:
        sample = data[:4096]
        odd = sample[1::2].count(0) > 0.3 * len(sample[1::2]) if len(sample) > 8 else False
        even = sample[0::2].count(0) > 0.3 * len(sample[0::2]) if len(sample) > 8 else False
        if odd != even:
            raise TextInputError(p, None, f"the {what} looks UTF-16-encoded (every other byte is NUL)",
                                 "save it as UTF-8")
        line, col = _line_col(data, nul)
        raise TextInputError(p, line, f"the {what} is binary, not text (NUL byte at column {col})",
                             f"give a UTF-8 text {what}")
    sample = data[:8192]
    controls = sum(1 for b in sample if b < 32 and b not in (9, 10, 13)) + sample.count(0x7f)
    if sample and controls > 0.02 * len(sample) + 1:
        raise TextInputError(p, None, f"the {what} is binary, not text ({controls} control bytes in its "
                             f"first {len(sample)})", f"give a UTF-8 text {what}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as e:
        line, col = _line_col(data, e.start)
        bad = data[e.start:e.start + 1].hex()
        try:
            data.decode("cp1252")
            guess = "it looks Latin-1/Windows-1252-encoded"
        except UnicodeDecodeError:
            guess = "it is not UTF-8"
        raise TextInputError(p, line, f"the {what} is not UTF-8: byte 0x{bad} at column {col} ({guess})",
                             "save it as UTF-8 (e.g. `iconv -f latin1 -t UTF-8`)") from None


def read_text(path: str | os.PathLike, what: str = "file", max_bytes: int = 4 << 20) -> str:
    """Read a user's text file: a regular file (not a FIFO, device or folder) of at most
    ``max_bytes``, UTF-8.

    Raises
    ------
    InputError
        Naming the file and the fix (missing, not a regular file, too large, not UTF-8, binary).
    """
    p = str(path)
    try:
        st = os.stat(p)
    except FileNotFoundError:
        raise TextInputError(p, None, f"cannot read the {what}: it does not exist", "check the path") from None
    except OSError as e:
        raise TextInputError(p, None, f"cannot read the {what}: {e.strerror or e}", "check the path") from None
    if stat.S_ISDIR(st.st_mode):
        raise TextInputError(p, None, f"the {what} is a folder", f"give the path of the {what} itself")
    if not stat.S_ISREG(st.st_mode):
        kind = "a FIFO" if stat.S_ISFIFO(st.st_mode) else "a device" if (
            stat.S_ISCHR(st.st_mode) or stat.S_ISBLK(st.st_mode)) else "a socket" if stat.S_ISSOCK(
            st.st_mode) else "not a regular file"
        raise TextInputError(p, None, f"the {what} is {kind}, not a regular file",
                             f"give a regular {what} (copy it to a file first)")
    if st.st_size > max_bytes:
        raise TextInputError(p, None, f"the {what} is {st.st_size} bytes, more than the limit of {max_bytes}",
                             f"is this the right {what}?")
    try:
        fd = os.open(p, os.O_RDONLY | getattr(os, "O_NONBLOCK", 0))
        try:
            if not stat.S_ISREG(os.fstat(fd).st_mode):  # swapped between stat and open
                raise TextInputError(p, None, f"the {what} is not a regular file", f"give a regular {what}")
            chunks, total = [], 0
            while True:
                b = os.read(fd, 1 << 20)
                if not b:
                    break
                total += len(b)
                if total > max_bytes:
                    raise TextInputError(p, None, f"the {what} is larger than the limit of {max_bytes} bytes",
                                         f"is this the right {what}?")
                chunks.append(b)
        finally:
            os.close(fd)
    except OSError as e:
        raise TextInputError(p, None, f"cannot read the {what}: {e.strerror or e}", "check the path") from None
    return decode_text(b"".join(chunks), p, what)


def _node_line(node: yaml.Node | None) -> int | None:
    return node.start_mark.line + 1 if node is not None and node.start_mark is not None else None


def check_yaml_tree(root: yaml.Node, path: str | os.PathLike | None = None, *, max_nodes: int = MAX_YAML_NODES,
                    max_chars: int = MAX_YAML_CHARS, max_depth: int = MAX_YAML_DEPTH) -> None:
    """Refuse a composed YAML tree whose aliases expand too far (a "billion laughs" bomb), that
    refers to itself, or that nests deeper than ``max_depth``.

    The cost is linear in the number of distinct nodes (expanded sizes are memoised per node).

    Raises
    ------
    InputError
    """
    p = None if path is None else str(path)
    memo: dict[int, tuple[int, int]] = {}
    on_path: set[int] = set()
    stack: list[tuple[yaml.Node, int]] = [(root, 0)]
    while stack:
        node, state = stack.pop()
        nid = id(node)
        if state == 0:
            if nid in memo:
                continue
            if nid in on_path:
                raise TextInputError(p, _node_line(node), "a YAML alias refers to the node that contains it "
                                     "(a recursive structure)", "remove the recursive alias (*name)")
            if len(on_path) >= max_depth:
                raise TextInputError(p, _node_line(node), f"YAML nesting deeper than {max_depth} levels",
                                     "flatten the structure")
            if isinstance(node, yaml.ScalarNode):
                memo[nid] = (1, len(node.value))
                continue
            on_path.add(nid)
            stack.append((node, 1))
            children = node.value if isinstance(node, yaml.SequenceNode) else \
                [c for kv in node.value for c in kv]
            for c in children:
                if id(c) not in memo:
                    stack.append((c, 0))
        else:
            on_path.discard(nid)
            children = node.value if isinstance(node, yaml.SequenceNode) else \
                [c for kv in node.value for c in kv]
            n, ch = 1, 0
            for c in children:
                cn, cc = memo[id(c)]
                n += cn
                ch += cc
            memo[nid] = (n, ch)
            if n > max_nodes or ch > max_chars:
                raise TextInputError(p, _node_line(node), f"the YAML expands to more than "
                                     f"{max_nodes if n > max_nodes else max_chars} "
                                     f"{'nodes' if n > max_nodes else 'characters'} through its aliases "
                                     "(&anchor / *alias); refused as a possible 'billion laughs' bomb",
                                     "write the values out, or use fewer nested aliases")


def _yaml_error(e: yaml.YAMLError, p: str | None) -> TextInputError:
    mark = getattr(e, "problem_mark", None) or getattr(e, "context_mark", None)
    line = mark.line + 1 if mark is not None else None
    msg = " ".join(str(x) for x in (getattr(e, "context", None), getattr(e, "problem", None)) if x) or str(e)
    return TextInputError(p, line, f"YAML syntax error: {msg}", "fix the indentation/quoting near this line "
                          "(YAML needs spaces, not tabs, and 'key: value' pairs)")


def compose_yaml(text: str, path: str | os.PathLike | None = None, loader: type = yaml.SafeLoader, *,
                 max_nodes: int = MAX_YAML_NODES, max_chars: int = MAX_YAML_CHARS,
                 max_depth: int = MAX_YAML_DEPTH) -> list[yaml.Node]:
    """Compose every document of ``text`` and bound each (:func:`check_yaml_tree`).

    Raises
    ------
    InputError
        Syntax errors (with their line), bombs, too deep nesting.
    """
    p = None if path is None else str(path)
    try:
        docs = list(yaml.compose_all(text, Loader=loader))
    except yaml.YAMLError as e:
        raise _yaml_error(e, p) from None
    except RecursionError:
        raise TextInputError(p, None, "YAML nesting too deep to parse", "flatten the structure") from None
    for d in docs:
        if d is not None:
            check_yaml_tree(d, p, max_nodes=max_nodes, max_chars=max_chars, max_depth=max_depth)
    return docs


def construct_yaml(node: yaml.Node | None, path: str | os.PathLike | None = None,
                   loader: type = yaml.SafeLoader) -> Any:
    """Construct python values of a composed (and checked) node with a safe loader."""
    p = None if path is None else str(path)
    if node is None:
        return None
    try:
        return loader("").construct_document(node)
    except yaml.YAMLError as e:
        err = _yaml_error(e, p)
        raise TextInputError(p, err.line or _node_line(node), f"YAML error: {err.message.split(': ', 1)[-1]}",
                             "fix the value (only plain YAML is allowed: no python/ or custom tags)") from None
    except (ValueError, TypeError, OverflowError, RecursionError) as e:
        raise TextInputError(p, _node_line(node), f"YAML value cannot be read: {short(str(e), 120)}",
                             "fix the value") from None


def load_yaml(text: str, path: str | os.PathLike | None = None, loader: type = yaml.SafeLoader, *,
              max_nodes: int = MAX_YAML_NODES, max_chars: int = MAX_YAML_CHARS,
              max_depth: int = MAX_YAML_DEPTH) -> Any:
    """``yaml.safe_load`` with bounds: one document (None when empty), aliases and nesting bounded.

    Raises
    ------
    InputError
    """
    docs = compose_yaml(text, path, loader, max_nodes=max_nodes, max_chars=max_chars, max_depth=max_depth)
    docs = [d for d in docs if d is not None] or [None]
    if len(docs) > 1:
        raise TextInputError(None if path is None else str(path), _node_line(docs[1]),
                             "more than one YAML document ('---')", "keep one document per file")
    return construct_yaml(docs[0], path, loader)


def load_yaml_file(path: str | os.PathLike, what: str = "YAML file", loader: type = yaml.SafeLoader,
                   max_bytes: int = 4 << 20, **bounds: int) -> Any:
    """:func:`read_text` then :func:`load_yaml`."""
    return load_yaml(read_text(path, what, max_bytes), path, loader, **bounds)


def _is_regular(path: str | os.PathLike) -> bool:
    try:
        return stat.S_ISREG(os.stat(path).st_mode)
    except OSError:
        return False


def require_regular_file(path: str | os.PathLike, what: str = "file") -> Path:
    """The path, when it is an existing regular file (else :class:`InputError`)."""
    p = Path(path)
    if not p.exists():
        raise TextInputError(str(p), None, f"the {what} does not exist", "check the path")
    if not _is_regular(p):
        raise TextInputError(str(p), None, f"the {what} is not a regular file", f"give a regular {what}")
    return p
