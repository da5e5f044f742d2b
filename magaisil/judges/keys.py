"""The one set of keys a person answers an offer with, at the console and on the review page.

Both trainers read them from here (the page gets them from the server), so a person who learnt them in one
place can use the other without relearning: ``a`` accept, ``r`` reject, ``s`` skip (no answer).
"""

from __future__ import annotations

# choice -> what the choice means for the offer: accepted True / False, or None for no answer
CHOICES: dict[str, bool | None] = {"accept": True, "reject": False, "skip": None}
# key -> choice, in the order they are listed to the person
KEYS: dict[str, str] = {"a": "accept", "r": "reject", "s": "skip"}


def key_list() -> str:
    """The keys as a person reads them: ``a = accept, r = reject, s = skip``."""
    return ", ".join(f"{key} = {choice}" for key, choice in KEYS.items())


def key_hint() -> str:
    """The keys as a short prompt suffix: ``[a/r/s]``."""
    return "[" + "/".join(KEYS) + "]"


def parse_answer(text: str) -> str | None:
    """The choice a typed answer names (its key or the whole word, any case), or None if it names none."""
    word = text.strip().lower()
    if word in KEYS:
        return KEYS[word]
    return word if word in CHOICES else None
