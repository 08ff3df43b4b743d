"""The one exception type user-facing failures raise.

The CLI turns a :class:`ProtoresError` into ``protores <command>: error: <message>`` and a
non-zero exit; anything else is a bug and shows its traceback.
"""


class ProtoresError(Exception):
    """A user-facing failure with a message that says what to fix (file, line, field)."""
