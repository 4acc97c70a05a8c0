"""Reading JSON or YAML documents with errors that name the file and the place."""

from __future__ import annotations

import json
from pathlib import Path

from safeplan.errors import InvalidInputError

__all__ = ["read_document"]


def read_document(path: str | Path) -> object:
    """Parse a JSON (``.json``) or YAML (anything else) file.

    Raises:
        InvalidInputError: the file is missing or malformed (message names the line).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError as exc:
        raise InvalidInputError("file not found", where=str(path)) from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise InvalidInputError(f"cannot read file: {exc}", where=str(path)) from exc
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except json.JSONDecodeError as exc:
            raise InvalidInputError(
                f"malformed JSON at line {exc.lineno}, column {exc.colno}: {exc.msg}",
                where=str(path),
            ) from exc
    import yaml

    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise InvalidInputError(f"malformed YAML{at}: {exc}", where=str(path)) from exc
