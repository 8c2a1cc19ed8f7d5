"""A parent's arbitration answers, remembered by the runtime.

``Schema.arbitrate`` is, by its contract, a function of its arguments (the READY and the awake
children) and of the parent's parameters. So the runtime asks a parent once per situation and
reuses the answer until the parent is commanded again (its state or its parameters change) or
another process takes its name, instead of a network round trip every time a child reports
while zero or several of its siblings are READY (at every iteration of every child, in a level
where two drivers are READY at once). A round trip that found no answer is not remembered.
"""

from __future__ import annotations

from dataclasses import dataclass

Situation = tuple[tuple[str, ...], tuple[str, ...]]  # (READY children, awake children)


@dataclass(frozen=True)
class Answer:
    """What a parent answered: ``winner`` None means it chose nobody."""

    winner: str | None


class ArbitrationMemory:
    """The answers of each parent, per situation; single-threaded (the runtime's worker)."""

    def __init__(self) -> None:
        self._answers: dict[str, dict[Situation, Answer]] = {}

    def recall(self, parent: str, ready: list[str], awake: list[str]) -> Answer | None:
        return self._answers.get(parent, {}).get((tuple(ready), tuple(awake)))

    def remember(self, parent: str, ready: list[str], awake: list[str],
                 winner: str | None) -> None:
        self._answers.setdefault(parent, {})[(tuple(ready), tuple(awake))] = Answer(winner)

    def forget(self, parent: str) -> None:
        """The parent was commanded, died or changed process: ask it again."""
        self._answers.pop(parent, None)
