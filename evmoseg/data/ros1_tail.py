"""The messages of a ROS1 bag that a recorder is still writing, as they become complete.

`rosbag record` writes `NAME.bag.active`: the version line, a bag header whose `index_pos` is
0 until the recording closes, then chunk after chunk (each followed by its index records); a
chunk being written has a data length of 0 until the recorder goes back and fills in its size.
The index (connections and chunk infos) comes last, where `index_pos` then points. rosbags
reads only indexed bags, so this reads the records in file order with rosbags' record parser
and yields each complete chunk's messages once. A record not yet complete ends a poll; the
next one starts there again.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from io import BytesIO
from pathlib import Path
from typing import BinaryIO

from rosbags.interfaces import Connection, ConnectionExtRosbag1, MessageDefinition
from rosbags.interfaces import MessageDefinitionFormat as Format
from rosbags.rosbag1.reader import (
    Header,
    ReaderError,
    RecordType,
    decompressors,
    normalize,
    read_bytes,
    read_uint32,
)
from rosbags.typesys.msg import normalize_msgtype

from evmoseg.errors import DataError

MAGIC = b"#ROSBAG V2.0\n"


@dataclass(frozen=True)
class TailMessage:
    """One message: its connection (topic, type, definition), record time (ns) and bytes."""

    connection: Connection
    record_ns: int
    raw: bytes


class Ros1Tail:
    """Follows the ROS1 bag file `path` (also one already closed) from its start.

    `poll()` returns the messages of the chunks completed since the last call; `finished` is
    True once the recorder has written the index and every chunk before it was read.
    """

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self._file: BinaryIO = open(self.path, "rb")  # noqa: SIM115  (closed by close())
        self.connections: dict[int, Connection] = {}
        self.finished = False
        self._pos: int | None = None  # the next record, once the bag header is complete

    def close(self) -> None:
        self._file.close()

    def __enter__(self) -> Ros1Tail:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def poll(self) -> list[TailMessage]:
        """The messages of every chunk completed since the last poll, in file order."""
        index_pos = self._index_pos()
        if index_pos is None or self.finished:
            return []
        out: list[TailMessage] = []
        f = self._file
        while not (index_pos and self._pos >= index_pos):
            f.seek(self._pos)
            try:
                header = Header.read(f)
                if header.get_uint8("op") == RecordType.CHUNK:
                    length = read_uint32(f)
                    if length == 0:
                        break  # the recorder is still writing this chunk
                    out.extend(self._chunk(header, read_bytes(f, length)))
                elif (message := self._record(header, f)) is not None:
                    out.append(message)  # a record outside any chunk
            except ReaderError:
                break  # the record is not complete yet
            self._pos = f.tell()
        self.finished = bool(index_pos) and self._pos >= index_pos
        return out

    def _index_pos(self) -> int | None:
        """The bag header's index_pos (0 while recording), None while the header itself is
        incomplete; sets the first record's position."""
        f = self._file
        f.seek(0)
        try:
            if read_bytes(f, len(MAGIC)) != MAGIC:
                raise DataError(self.path, "not a ROS1 bag (no '#ROSBAG V2.0' line)")
            header = Header.read(f, RecordType.BAGHEADER)
            index_pos = header.get_uint64("index_pos")
            f.seek(read_uint32(f), os.SEEK_CUR)
        except ReaderError:
            return None
        if self._pos is None:
            self._pos = f.tell()
        return index_pos

    def _chunk(self, header: Header, data: bytes) -> list[TailMessage]:
        """The messages of a chunk's records (registering its connections)."""
        compression = header.get_string("compression")
        if compression not in decompressors:
            raise DataError(self.path, f"chunk compression {compression!r} unsupported")
        chunk = decompressors[compression](data)
        out = []
        src = BytesIO(chunk)
        while src.tell() < len(chunk):
            try:
                message = self._record(Header.read(src), src)
            except ReaderError as e:
                raise DataError(self.path, f"corrupt chunk before byte {self._pos}: {e}") from e
            if message is not None:
                out.append(message)
        return out

    def _record(self, header: Header, src: BinaryIO) -> TailMessage | None:
        """Read the rest of the record `header` began from `src`: a message, or None for a
        connection (registered) and the index records."""
        op = header.get_uint8("op")
        if op == RecordType.CONNECTION:
            self._connection(header, Header.read(src))
            return None
        data = read_bytes(src, read_uint32(src))
        if op != RecordType.MSGDATA:
            return None
        conn = header.get_uint32("conn")
        if conn not in self.connections:
            raise DataError(self.path, f"message of unknown connection {conn}")
        return TailMessage(self.connections[conn], header.get_time("time"), data)

    def _connection(self, header: Header, data: Header) -> None:
        conn = header.get_uint32("conn")
        if conn in self.connections:
            return
        self.connections[conn] = Connection(
            conn,
            normalize(header.get_string("topic")),
            normalize_msgtype(data.get_string("type")),
            MessageDefinition(Format.MSG, data.get_string("message_definition")),
            data.get_string("md5sum"),
            0,
            ConnectionExtRosbag1(None, None),
            None,
        )
