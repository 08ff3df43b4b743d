"""Reading a JSON file with an error a user can act on: it names the file, and the line
and column where the text stops being JSON. Every JSON file the project reads goes
through :func:`read_json`, so the messages are the same everywhere."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Type, Union

from .errors import ProtoresError

__all__ = ["read_json"]


def read_json(path: Union[str, Path], what: str = "", missing_hint: str = "",
              error: Type[Exception] = ProtoresError) -> Any:
    """The parsed contents of ``path``.

    Args:
        what: what the file is, for the "cannot read" message (``"joint config"``).
        missing_hint: if given, a missing file says ``PATH: missing (HINT)``.
        error: the exception class to raise (default :class:`ProtoresError`).

    Raises ``error("PATH: cannot read WHAT (reason)")``, ``error("PATH: not UTF-8 text")``
    or ``error("PATH: line L column C: not valid JSON (reason)")``.
    """
    path = Path(path)
    if missing_hint and not path.is_file():
        raise error(f"{path}: missing ({missing_hint})")
    try:
        text = path.read_bytes().decode("utf-8")
    except OSError as exc:
        raise error(f"{path}: cannot read{' ' + what if what else ''} ({exc.strerror})") from None
    except UnicodeDecodeError:
        raise error(f"{path}: not UTF-8 text") from None
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{path}: line {exc.lineno} column {exc.colno}: not valid JSON ({exc.msg})") from None
