"""Text from files and the command line made safe for a terminal (no heavy imports: cli/_main uses it).

Track names (a file's stem), provenance comments, config strings, file names and messages quoting
them can hold terminal control sequences (``ESC ]0;title BEL`` retitles the window, others move the
cursor, rewrite lines or, on some terminals, answer back). :func:`for_terminal` replaces every
control character (C0 but newline and tab where kept, DEL, C1), the bidirectional-override
characters and lone surrogates (undecodable file-name bytes) by the escapes ``repr`` writes
(``\\n``, ``\\x1b``, ``\\u202e``, ``\\udcff``); all other text, backslashes included, is left as
it is. JSON output needs none of it: ``json.dumps`` escapes every control character (``\\u001b``)."""

from __future__ import annotations

import re

_OTHERS = "\x00-\x08\x0b-\x1f\x7f-\x9f\u061c\u200e\u200f\u202a-\u202e\u2066-\u2069\ud800-\udfff"
_UNSAFE = {True: re.compile(f"[{_OTHERS}]"), False: re.compile(f"[\n{_OTHERS}]")}  # by: newlines kept


def _escape(m: re.Match) -> str:
    return repr(m.group(0))[1:-1]  # \n, \r, \x1b, \x9b, \u202e, \udcff


def for_terminal(text: str, lines: bool = True) -> str:
    """``text`` with control characters escaped; ``lines`` keeps newlines (tabs are always kept)."""
    return _UNSAFE[bool(lines)].sub(_escape, str(text))
