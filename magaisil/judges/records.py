"""The durable record of a trainer's answers: :class:`Decision` and its JSON-lines :class:`DecisionLog`.

Kept apart from :mod:`magaisil.judges.base` (offers and the judge protocol) so each stays one reading.
"""

from __future__ import annotations

import json
import os
import warnings
from dataclasses import asdict, dataclass, fields
from pathlib import Path
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from magaisil.judges.base import Offer


@dataclass
class Decision:
    """The trainer's answer to one offer; ``accepted=None`` means no answer (skip, timeout, dropped)."""

    offer_id: int
    episode: int
    agent: str
    group: str
    accepted: bool | None
    # Who answered: "simulated", "console", "browser"; or why there is no answer: "timeout", "eof",
    # "dropped" (queue full), "closed" (training ended first), "error" (the judge's worker failed); or what
    # the offer desk decided without asking (magaisil.judges.asking): "unseen" (a failed episode, rejected
    # without being shown), "not_asked" (left out by the query budget's selector), "learned" (decided by
    # the learned judge, magaisil.judges.learned).
    source: str
    # Wall-clock times (Unix seconds) at which a person was shown the offer and answered it; None where
    # nobody looked (simulated trainer, desk decisions, drops). Logs written before these existed lack them.
    shown_at: float | None = None
    answered_at: float | None = None
    # The learned judge's P(accept): of its own decision (source "learned") or, on an audited offer, of the
    # guess the trainer's answer was compared with. None (and absent from the log line) everywhere else.
    probability: float | None = None

    @classmethod
    def for_offer(
        cls,
        offer: Offer,
        accepted: bool | None,
        source: str,
        shown_at: float | None = None,
        answered_at: float | None = None,
        probability: float | None = None,
    ) -> Decision:
        """The decision on ``offer``; an audited offer's carries the learned judge's guess along."""
        if probability is None:
            probability = offer.audit
        return cls(
            offer.offer_id,
            offer.episode,
            offer.agent,
            offer.group,
            accepted,
            source,
            shown_at,
            answered_at,
            probability,
        )

    def record(self) -> dict[str, Any]:
        """The decision log's line: every field, less ``probability`` where there is none (so the logs of
        runs without a learned judge are as before)."""
        line = asdict(self)
        if line["probability"] is None:
            del line["probability"]
        return line


_DECISION_FIELDS = [f.name for f in fields(Decision)]
# absent from logs written before they existed (probability: from runs without a learned judge)
_OPTIONAL_FIELDS = {"shown_at", "answered_at", "probability"}
_REQUIRED_FIELDS = [f for f in _DECISION_FIELDS if f not in _OPTIONAL_FIELDS]


class DecisionLog:
    """Append-only JSON-lines record of decisions, durable before training acts on them.

    A crash in the middle of a write can leave a torn last line (no trailing newline, not valid JSON): it is
    ignored with a warning on :meth:`read`, and cut off when the log is reopened so appends stay valid. Any
    other unreadable line means the file was edited or damaged, and raises naming the file and line.
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._repair()

    def _repair(self) -> None:
        if not self.path.is_file():
            return
        data = self.path.read_bytes()
        if not data or data.endswith(b"\n"):
            return
        cut = data.rfind(b"\n") + 1
        try:
            json.loads(data[cut:])
        except ValueError:
            warnings.warn(
                f"{self.path}: removing a torn last line left by an interrupted write", stacklevel=3
            )
            with self.path.open("r+b") as f:
                f.truncate(cut)
            return
        with self.path.open("ab") as f:
            f.write(b"\n")

    def append(self, decisions: list[Decision]) -> None:
        """Write, flush and fsync ``decisions``."""
        if not decisions:
            return
        with self.path.open("a", encoding="utf-8") as f:
            for decision in decisions:
                f.write(json.dumps(decision.record()) + "\n")
            f.flush()
            os.fsync(f.fileno())

    def truncate(self, keep_below_offer_id: int) -> None:
        """Keep only the decisions on offers ``< keep_below_offer_id`` (atomically: temp file + rename).

        A resumed run regenerates the offers made after its checkpoint; a judge that re-decides them
        (:attr:`Judge.replays_log_on_resume` false) must not find its old answers still in the log.
        """
        kept = [d for d in self.read() if d.offer_id < keep_below_offer_id]
        tmp = self.path.with_name(self.path.name + ".tmp")
        with tmp.open("w", encoding="utf-8") as f:
            f.write("".join(json.dumps(d.record()) + "\n" for d in kept))
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, self.path)

    def read(self) -> list[Decision]:
        """All decisions in the file, in write order."""
        if not self.path.is_file():
            return []
        text = self.path.read_text(encoding="utf-8")
        lines = text.split("\n")
        torn = lines.pop()  # "" when the file ends with a newline
        decisions = [self._parse(line, number) for number, line in enumerate(lines, start=1)]
        if torn:
            try:
                decisions.append(self._parse(torn, len(lines) + 1))
            except ValueError:
                warnings.warn(f"{self.path}: ignoring a torn last line {len(lines) + 1}", stacklevel=2)
        return decisions

    def _parse(self, line: str, number: int) -> Decision:
        try:
            obj = json.loads(line)
        except ValueError as err:
            raise ValueError(f"{self.path} line {number}: not valid JSON ({err})") from err
        if (
            not isinstance(obj, dict)
            or not set(_REQUIRED_FIELDS) <= set(obj)
            or not set(obj) <= set(_DECISION_FIELDS)
        ):
            raise ValueError(f"{self.path} line {number}: expected an object with keys {_DECISION_FIELDS}")
        if obj["accepted"] not in (True, False, None):
            raise ValueError(f"{self.path} line {number}: accepted must be true, false or null")
        return Decision(**obj)
