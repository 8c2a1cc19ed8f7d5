"""Schema kinds and states, as the JDE architecture defines them (paper, sections 2.1-2.3)."""

from enum import StrEnum


class SchemaKind(StrEnum):
    """What a schema produces."""

    PERCEPTIVE = "perceptive"
    """Builds and keeps updated a stimulus; only SLEPT or ACTIVE."""

    ACTUATION = "actuation"
    """Takes control decisions: motor commands or the activation of children."""


class SchemaState(StrEnum):
    """Where a schema stands in the action-selection competition."""

    SLEPT = "SLEPT"
    """Not running; nobody has woken it (or its parent put it back to sleep)."""

    CHECKING = "CHECKING"
    """Woken by its parent; iterates and checks its preconditions, which do not hold."""

    READY = "READY"
    """Woken and its preconditions hold: a candidate for its level's competition."""

    ACTIVE = "ACTIVE"
    """The winner of its level (or a woken perceptive schema): may command motors and wake
    children. Only ACTIVE schemas have awake children."""

    @property
    def awake(self) -> bool:
        return self is not SchemaState.SLEPT

