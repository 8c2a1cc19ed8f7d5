"""Reading a recording back (the ``mcap`` library), including one cut short by a crash.

The file is read as a stream of records, not through its summary: a recorder killed in the
middle leaves no summary and a last chunk whose length was never filled in, and everything
up to that chunk is still there. Records come in the order they were written.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.exceptions import McapError
from mcap.records import Channel, Message, Metadata
from mcap.stream_reader import StreamReader

from viewer.topics import ALIVE, REPLY

SAMPLE = "sample"
REPLY_KIND = "reply"
ALIVE_KIND = "alive"
INFO = "jde.recording"  # name of the metadata record describing the recording


@dataclass(frozen=True)
class RawRecord:
    """One raw message of a recording: a sample published on ``key``, a reply to a query on
    ``key``, or a liveliness change of the token ``key`` (``data`` is msgpack)."""

    kind: str
    key: str
    data: bytes
    log_time: int  # ns, wall clock of the recorder when it received the message


@dataclass
class Contents:
    """What :func:`read` found, filled as the records stream by."""

    info: dict[str, str] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    truncated: bool = False  # the file ended in the middle (a recorder that crashed)


def split_topic(topic: str) -> tuple[str, str] | None:
    """(kind, key) of a raw channel's topic, None for Foxglove's channels."""
    if topic.startswith("/"):
        return None
    if topic.endswith(REPLY):
        return REPLY_KIND, topic[:-len(REPLY)]
    if topic.endswith(ALIVE):
        return ALIVE_KIND, topic[:-len(ALIVE)]
    return SAMPLE, topic


def messages(path: str | Path, contents: Contents | None = None
             ) -> Iterator[tuple[Channel, Message]]:
    """Every message of the file with its channel, in file order. ``contents`` (optional) is
    filled with the channels, the recording's metadata and whether the file was cut short."""
    contents = contents if contents is not None else Contents()
    with open(path, "rb") as stream:
        reader = StreamReader(stream, skip_magic=False)
        try:
            for record in reader.records:
                if isinstance(record, Channel):
                    contents.channels[record.id] = record
                elif isinstance(record, Message):
                    channel = contents.channels.get(record.channel_id)
                    if channel is not None:
                        yield channel, record
                elif isinstance(record, Metadata) and record.name == INFO:
                    contents.info.update(record.metadata)
        except (McapError, EOFError, ValueError):
            contents.truncated = True


def raw_records(path: str | Path, contents: Contents | None = None) -> Iterator[RawRecord]:
    """The raw jde channels only (what a replay republishes), in file order."""
    for channel, message in messages(path, contents):
        split = split_topic(channel.topic)
        if split is not None:
            yield RawRecord(split[0], split[1], bytes(message.data), message.log_time)
