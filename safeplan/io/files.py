"""Reading JSON or YAML documents with errors that name the file and the place, and writing files.

Every safeplan input file (scenario, scene, MoveIt PlanningScene, task,
MotionPlanRequest) is read by :func:`read_document`, so the formats agree on
(docs/formats.md, "Numbers and limits"):

- size: files larger than ``TOL.max_file_bytes`` are refused before they are read;
- duplicate mapping keys are refused in JSON and YAML, naming the key and its line;
- nesting deeper than ``TOL.max_nesting`` levels is refused (never a RecursionError);
- YAML follows one number rule (:mod:`safeplan.io.yaml_`: ``1e-3`` is a number) and
  its aliases cannot expand past ``TOL.max_document_nodes`` values.

The numbers inside are then read by :mod:`safeplan.io.values`.

Every file safeplan writes goes through :func:`write_atomic` (a temporary file in the
same directory, then ``os.replace``), so a failed write leaves the previous file
intact; :func:`check_writable` refuses an output that clearly cannot be written before
any work is done. Both raise :class:`~safeplan.errors.OutputError`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import stat
import tempfile
from collections.abc import Callable, Collection
from pathlib import Path
from typing import IO

from safeplan.errors import InvalidInputError, OutputError
from safeplan.io.values import short_repr
from safeplan.tolerances import TOL

__all__ = ["check_writable", "is_file", "one_line", "read_document", "write_atomic"]

_MB = 10**6  # messages give sizes in decimal megabytes
#: a JSON string (possibly a key, then its colon) or a bracket, for locating duplicates
_JSON_TOKEN = re.compile(r'"(?:[^"\\]|\\.)*"(\s*:)?|[\[\]{}]', re.S)
_JSON_STRING = re.compile(r'"(?:[^"\\]|\\.)*"', re.S)
_JSON_EMPTY = re.compile(r"\[\s+\]|\{\s+\}")


def read_document(path: str | Path) -> object:
    """Parse a JSON (``.json``) or YAML (anything else) file.

    Raises:
        InvalidInputError: the file is missing, unreadable, too large, malformed,
            nested too deeply, or has a duplicate key (the message names the file and,
            where known, the line).
    """
    path = Path(path)
    text = _read_text(path)
    if path.suffix.lower() == ".json":
        return _parse_json(text, str(path))
    return _parse_yaml(text, str(path))


def _read_text(path: Path) -> str:
    where = str(path)
    limit = TOL.max_file_bytes
    try:
        size = path.stat().st_size
        if size > limit:
            raise InvalidInputError(
                f"the file has {size / _MB:.1f} MB; files over {limit / _MB:.0f} MB are refused",
                where=where,
            )
        with path.open("rb") as f:
            data = _read_at_most(f, limit + 1)
    except FileNotFoundError as exc:
        raise InvalidInputError("file not found", where=where) from exc
    except OSError as exc:
        raise InvalidInputError(f"cannot read file: {exc}", where=where) from exc
    except ValueError as exc:  # a NUL character in the path (from a task or scene file)
        raise InvalidInputError(f"cannot read file: {exc} in its name", where=where) from None
    if len(data) > limit:  # a device or a file that grew while being read
        raise InvalidInputError(f"more than {limit / _MB:.0f} MB; refused", where=where)
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise InvalidInputError(f"cannot read file: {exc}", where=where) from exc


def _read_at_most(f, limit: int) -> bytes:
    """Up to ``limit`` bytes, in chunks (``f.read(limit)`` would allocate ``limit`` at once)."""
    chunks, total = [], 0
    while total < limit:
        chunk = f.read(min(2**20, limit - total))
        if not chunk:
            break
        chunks.append(chunk)
        total += len(chunk)
    return b"".join(chunks)


# ---------------------------------------------------------------------- JSON
class _DuplicateKeyError(Exception):
    def __init__(self, key: str) -> None:
        super().__init__(key)
        self.key = key


def _unique_pairs(pairs: list[tuple[str, object]]) -> dict:
    out = dict(pairs)
    if len(out) == len(pairs):
        return out
    out = {}  # some key repeats: name the first one that does
    for key, value in pairs:
        if key in out:
            raise _DuplicateKeyError(key)
        out[key] = value
    return out


def _parse_json(text: str, where: str) -> object:
    too_deep = f"nested deeper than {TOL.max_nesting} levels"
    # Python's parser builds the whole document first: count its values beforehand, so a
    # file within the size limit cannot cost gigabytes (33 million ``[]`` in 100 MB)
    if len(text) > TOL.max_document_nodes and _json_value_count(text) > TOL.max_document_nodes:
        raise InvalidInputError(f"more than {TOL.max_document_nodes} values", where=where)
    try:
        doc = json.loads(text, object_pairs_hook=_unique_pairs)
    except json.JSONDecodeError as exc:
        raise InvalidInputError(
            f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}", where=where
        ) from exc
    except _DuplicateKeyError as exc:
        raise InvalidInputError(_duplicate_json_key(text, exc.key), where=where) from None
    except RecursionError:  # deeper than the interpreter's stack: far past the limit
        raise InvalidInputError(too_deep, where=where) from None
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise InvalidInputError(f"malformed JSON: {exc}", where=where) from exc
    problem = _shape_problem(doc)
    if problem is not None:
        raise InvalidInputError(problem, where=where)
    return doc


def _json_value_count(text: str) -> int:
    """The number of values :func:`_shape_problem` would count, read off the raw text.

    Outside strings, every value but the root follows one ``[``, ``,`` or ``:``, and every
    key one ``{`` or ``,``; an empty ``[]`` or ``{}`` has a bracket but nothing after it.
    Exact for valid JSON whenever it matters (at most the limit, or past it), for
    malformed text an estimate (its parse fails anyway). A value takes at least one
    character, so this is only needed for texts longer than the limit.
    """
    bare = _JSON_STRING.sub('""', text)
    count = 1 + bare.count("[") + bare.count("{") + bare.count(",") + bare.count(":")
    count -= bare.count("[]") + bare.count("{}")
    if count <= TOL.max_document_nodes:
        return count
    # empty brackets with blanks inside ("[ ]") were counted as one value each: there
    # are at most as many as blanks, and counting them exactly takes a slow regex
    blanks = sum(bare.count(c) for c in " \t\n\r")
    if count - blanks > TOL.max_document_nodes:
        return count
    return count - _JSON_EMPTY.subn("", bare)[1]


def _duplicate_json_key(text: str, key: str) -> str:
    """Message for a duplicate key: its line and that of its first occurrence."""
    stack: list[dict | None] = []
    for m in _JSON_TOKEN.finditer(text):
        tok = m.group(0)
        if tok in "[{":
            stack.append({} if tok == "{" else None)
        elif tok in "]}":
            if stack:
                stack.pop()
        elif m.group(1) and stack and stack[-1] is not None:
            name = json.loads(tok[: tok.rindex(":")].rstrip())
            line = text.count("\n", 0, m.start()) + 1
            if name in stack[-1]:
                col = m.start() - text.rfind("\n", 0, m.start())
                return (
                    f"duplicate key {short_repr(name)} at line {line}, column {col} "
                    f"(first given at line {stack[-1][name]})"
                )
            stack[-1][name] = line
    return f"duplicate key {short_repr(key)}"


def _shape_problem(doc: object) -> str | None:
    """Why a parsed JSON document is refused (too deep, too many values), or None.

    Counted as YAML counts them: every value is a level, a mapping entry is two values.
    """
    if _shape_within_limits(doc):
        return None  # the walk below would find nothing
    stack = [(doc, 1)]
    count = 0
    while stack:
        value, depth = stack.pop()
        count += 1
        if depth > TOL.max_nesting:
            return f"nested deeper than {TOL.max_nesting} levels"
        if count > TOL.max_document_nodes:
            return f"more than {TOL.max_document_nodes} values"
        if isinstance(value, dict):
            count += len(value)  # the keys
            stack.extend((v, depth + 1) for v in value.values())
        elif isinstance(value, list):
            stack.extend((v, depth + 1) for v in value)
    return None


def _shape_within_limits(doc: object) -> bool:
    """Whether ``doc`` has at most ``TOL.max_document_nodes`` values and ``TOL.max_nesting`` levels.

    The values :func:`_shape_problem` counts, with only the lists and mappings visited
    one by one (their scalar items are counted in bulk): True means that walk finds no
    problem; False leaves the message to it.
    """
    stack = [(doc, 1)]
    count = 0
    deepest = 0
    while stack:
        value, depth = stack.pop()
        count += 1
        deepest = max(deepest, depth)
        items: Collection
        if isinstance(value, dict):
            count += len(value)  # the keys
            items = value.values()
        elif isinstance(value, list):
            items = value
        else:
            continue
        nested = [v for v in items if isinstance(v, (dict, list))]
        leaves = len(items) - len(nested)
        if leaves:
            count += leaves
            deepest = max(deepest, depth + 1)
        stack.extend((v, depth + 1) for v in nested)
        if count > TOL.max_document_nodes or deepest > TOL.max_nesting:
            return False
    return count <= TOL.max_document_nodes and deepest <= TOL.max_nesting


# ---------------------------------------------------------------------- YAML
def _parse_yaml(text: str, where: str) -> object:
    from safeplan.io.yaml_ import DocumentError, YAMLError, load_yaml

    try:
        return load_yaml(text)
    except DocumentError as exc:
        raise InvalidInputError(str(exc), where=where) from None
    except YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        parts = [getattr(exc, "context", None), getattr(exc, "problem", None)]
        what = ", ".join(p for p in parts if p) or " ".join(str(exc).split())
        raise InvalidInputError(f"malformed YAML{at}: {what}", where=where) from exc
    except ValueError as exc:  # e.g. an integer literal of more than 4300 digits
        raise InvalidInputError(f"malformed YAML: {exc}", where=where) from exc


def is_file(path: str | Path) -> bool:
    """``Path(path).is_file()``, False (not an OSError) for names the system refuses.

    Python 3.11 raises for a name longer than the file system allows (ENAMETOOLONG)
    instead of answering False; a NUL character raises ValueError.
    """
    try:
        return Path(path).is_file()
    except (OSError, ValueError):
        return False


def one_line(text: object) -> str:
    """``text`` on one line: runs of whitespace, newlines included, become one space."""
    return " ".join(str(text).split())


# ---------------------------------------------------------------------- output files
def _target(path: str | os.PathLike) -> tuple[Path, bool]:
    """The file to write for ``path`` and whether it is written in place (not replaced).

    Raises:
        OutputError: see :func:`check_writable`.
    """
    text = os.fspath(path)
    if not text:
        raise OutputError("''", "empty file name")
    try:
        return _inspect(text)
    except OSError as exc:  # e.g. a name too long, a folder that cannot be searched
        raise OutputError(text, exc.strerror or one_line(exc)) from exc


def _inspect(text: str) -> tuple[Path, bool]:
    p = Path(text)
    if p.absolute().parts[1:2] in (("dev",), ("proc",)):  # /dev/stdout, /proc/self/fd/N
        if p.is_dir() or not os.access(p, os.W_OK):
            raise OutputError(text, "not a writable file")
        return p, True
    if p.is_symlink():  # replace the file the link points to, not the link
        p = Path(os.path.realpath(p))
    if p.is_dir():
        raise OutputError(text, "is a directory")
    if p.exists():
        mode = p.stat().st_mode
        if not stat.S_ISREG(mode):  # /dev/stdout, a FIFO: nothing to replace atomically
            if not os.access(p, os.W_OK):
                raise OutputError(text, "permission denied")
            return p, True
        if not mode & (stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH) or not os.access(p, os.W_OK):
            raise OutputError(text, "read-only file")
    parent = p.parent
    if not parent.exists():
        raise OutputError(text, f"directory {parent} does not exist")
    if not parent.is_dir():
        raise OutputError(text, f"{parent} is not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputError(text, f"permission denied: cannot create files in {parent}")
    return p, False


def check_writable(path: str | os.PathLike) -> Path:
    """Fail early, before any work, when ``path`` clearly cannot be written.

    Atomic replacement creates a temporary file next to ``path``, so its directory
    must be writable. A file without any write permission bit is read-only on
    purpose and is not replaced (not even by root). A symbolic link is followed;
    a device, a FIFO and anything under ``/dev`` or ``/proc`` (``/dev/stdout``) are
    written in place.

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: empty path, ``path`` is a directory or a read-only file, its
            directory is missing, not a directory or not writable.
    """
    _target(path)
    return Path(path)


def _new_file_mode(p: Path) -> int:
    """Permission bits for the replacement: the old file's, else 0o666 minus the umask."""
    with contextlib.suppress(FileNotFoundError):
        return stat.S_IMODE(p.stat().st_mode)
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


def write_atomic(
    path: str | os.PathLike, data: str | bytes | Callable[[IO[bytes]], object]
) -> Path:
    """Write a file atomically: a temporary file in the same directory, then ``os.replace``.

    A failed or interrupted write leaves the previous file (if any) intact and no
    temporary file behind.

    Args:
        path: the file to write (checked by :func:`check_writable` first).
        data: text (written as UTF-8), bytes, or a function that writes to the binary
            file object it is given (e.g. ``lambda f: fig.savefig(f, format="png")``).

    Returns:
        ``path`` as a :class:`~pathlib.Path`.

    Raises:
        OutputError: the file cannot be written (the reason is the system's).
    """
    p, in_place = _target(path)

    def fill(f: IO[bytes]) -> None:
        if callable(data):
            data(f)
        else:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
        f.flush()

    tmp: str | None = None
    try:
        if in_place:
            with open(p, "wb") as f:
                fill(f)
            return Path(path)
        fd, tmp = tempfile.mkstemp(prefix=f".{p.name}.", suffix=".tmp", dir=p.parent)
        with os.fdopen(fd, "wb") as f:
            fill(f)
            os.fsync(f.fileno())
        os.chmod(tmp, _new_file_mode(p))
        os.replace(tmp, p)
        tmp = None
    except OSError as exc:
        raise OutputError(os.fspath(path), exc.strerror or one_line(exc)) from exc
    finally:
        if tmp is not None:
            with contextlib.suppress(OSError):
                os.unlink(tmp)
    return Path(path)
