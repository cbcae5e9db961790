# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Read what is readable of a damaged log: an MCAP file record by record, a rosbag2
SQLite file row by row.

Both readers keep every message that parses and deserializes, skip the rest, and say
what they skipped and where (``lost``: one line; ``spans``: (first, last) log time [ns]
of each damaged stretch, None where unknown).  They offer the parts of rosbags'
``AnyReader`` that the replay uses (``connections``, ``message_count``, ``start_time``,
``messages``, ``deserialize``).
"""
from __future__ import annotations

import sqlite3
import struct
import zlib
from pathlib import Path

from .bagio import TYPESTORE

__all__ = ['McapSalvageReader', 'Db3SalvageReader']

_MAGIC = b'\x89MCAP0\r\n'
_SCHEMA, _CHANNEL, _MESSAGE, _CHUNK, _DATA_END = 0x03, 0x04, 0x05, 0x06, 0x0F
_OPS = frozenset(range(0x01, 0x11))
#: Damaged stretches named in ``lost`` (the rest are counted; ``spans`` holds them all).
SHOWN = 5
#: A chunk that says it holds more than this [bytes] once decompressed is not read.
MAX_CHUNK_BYTES = 1 << 30


class _Conn:
    """A topic of a salvaged log (the fields the replay uses from rosbags connections)."""

    def __init__(self, topic: str, msgtype: str):
        self.topic, self.msgtype = topic, msgtype


class _Salvaged:
    """Messages kept, connections, and what was lost."""

    def __init__(self):
        self.connections, self.message_count, self.start_time = [], 0, 0
        self.lost: str | None = None         # what was skipped, one line
        self.spans: list = []
        self.damaged_messages = 0
        self._msgs: list = []

    def _finish(self, damage: list):
        self._msgs.sort(key=lambda m: m[1])
        self.message_count = len(self._msgs)
        self.start_time = self._msgs[0][1] if self._msgs else 0
        if damage or self.damaged_messages:
            t0 = self.start_time
            parts = []
            for where, first, last in damage[:SHOWN]:
                if first is None and last is None:
                    when = ''
                elif last is None:
                    when = f' (after log time {(first - t0) / 1e9:.2f} s)'
                elif first is None:
                    when = f' (before log time {(last - t0) / 1e9:.2f} s)'
                else:
                    when = f' (log time {(first - t0) / 1e9:.2f}-{(last - t0) / 1e9:.2f} s)'
                parts.append(f'{where}{when}')
            self.spans = [(first, last) for _w, first, last in damage]
            if len(damage) > SHOWN:
                parts.append(f'{len(damage) - SHOWN} more damaged stretches')
            if self.damaged_messages:
                parts.append(f'{self.damaged_messages} messages that do not deserialize')
            self.lost = (f'skipped {"; ".join(parts)}; kept {self.message_count} messages')

    def _keep(self, conn, t: int, raw) -> bool:
        if not isinstance(raw, (bytes, bytearray, memoryview)):
            self.damaged_messages += 1
            return False
        raw = bytes(raw)
        try:
            t = int(t)
            TYPESTORE.deserialize_cdr(raw, conn.msgtype)
        except Exception:  # noqa: B902 - any damage in the payload
            self.damaged_messages += 1
            return False
        self._msgs.append((conn, int(t), raw))
        return True

    def close(self):
        self._msgs = []

    def messages(self, connections=()):
        topics = {c.topic for c in connections}
        return iter([m for m in self._msgs if m[0].topic in topics])

    @staticmethod
    def deserialize(raw, msgtype):
        return TYPESTORE.deserialize_cdr(raw, msgtype)


def _u(data, pos, n):
    return int.from_bytes(data[pos:pos + n], 'little')


def _string(data, pos):
    n = _u(data, pos, 4)
    return data[pos + 4:pos + 4 + n].decode(), pos + 4 + n


def _record(data, pos, limit):
    """(op, body start, end) of a plausible record at ``pos`` within ``limit``, else None."""
    if pos + 9 > limit or data[pos] not in _OPS:
        return None
    end = pos + 9 + _u(data, pos + 1, 8)
    return (data[pos], pos + 9, end) if end <= limit else None


def _in_step(data, pos, limit):
    """A record at ``pos`` that ends at ``limit`` or where another one starts."""
    r = _record(data, pos, limit)
    if r is None:
        return None
    if r[2] == limit or _record(data, r[2], limit) is not None:
        return r
    return None


class McapSalvageReader(_Salvaged):
    """Every readable message of an MCAP file, whatever its damage.

    Top-level records are walked by their lengths.  Where a record does not fit (a damaged
    length, a cut file), the walk skips to the next offset where records follow one
    another again, so a damaged chunk header costs that chunk, never the chunks after
    it; an uncompressed chunk's messages are found the same way inside it.  A compressed
    chunk that does not decompress, or fails its CRC, is skipped whole (its log time range
    is reported); an uncompressed one that fails its CRC keeps its messages and is
    reported as unverified.  A message is kept when its channel is known (chunks and the
    summary both carry the channels) and its payload deserializes.
    """

    def __init__(self, path: Path):
        super().__init__()
        self.path = Path(path)

    def open(self):
        data = self.path.read_bytes()
        whole = data.endswith(_MAGIC) and len(data) >= 16
        limit = len(data) - 8 if whole else len(data)
        self._schemas, self._chans, self._by_topic = {}, {}, {}
        self._pending = []                    # messages met before their channel
        self._summary = False                 # past DataEnd: the index, no messages
        self._open = []                       # damage entries waiting for a log time
        self._last_t = None
        damage = []
        self._walk(data, len(_MAGIC), limit, damage, top=True)
        if not whole:
            damage.append([f'the end of the file (cut at byte {len(data)})',
                           self._last_t, None])
        for cid, t, raw in self._pending:
            conn = self._chans.get(cid)
            if conn is None:
                self.damaged_messages += 1
            else:
                self._keep(conn, t, raw)
        self.connections = list(self._by_topic.values())
        self._finish([d for d in damage if d[0]])

    def _walk(self, data, pos, limit, damage, top):
        """Records of ``data[pos:limit]``; damaged stretches skipped to where records
        follow one another again.  Each damage entry is [what, log time before, after]."""
        while pos < limit:
            r = _in_step(data, pos, limit)
            if r is None:
                start = pos
                pos += 1
                while pos < limit and _in_step(data, pos, limit) is None:
                    pos += 1
                if pos >= limit and not top:
                    what = f'{pos - start} damaged bytes at the end of a chunk'
                elif self._summary:
                    what = f'damaged summary bytes {start}-{pos} (an index: no message)'
                elif top:
                    what = f'damaged bytes {start}-{pos}'
                else:
                    what = f'{pos - start} damaged bytes in a chunk'
                self._damage(damage, what)
                continue
            op, body, end = r
            if op == _DATA_END and top:
                self._summary = True
            elif op != _CHUNK or top:              # chunks do not nest
                self._one(data, op, body, end, damage)
            pos = end

    def _damage(self, damage, what, first=None, last=None):
        entry = [what, self._last_t if first is None else first, last]
        damage.append(entry)
        if last is None:
            self._open.append(entry)

    def _one(self, data, op, body, end, damage):
        try:
            if op == _SCHEMA:
                sid = _u(data, body, 2)
                self._schemas[sid], _p = _string(data, body + 2)
            elif op == _CHANNEL:
                cid, sid = _u(data, body, 2), _u(data, body + 2, 2)
                topic, _p = _string(data, body + 4)
                if sid in self._schemas:
                    self._chans[cid] = self._by_topic.setdefault(
                        topic, _Conn(topic, self._schemas[sid]))
            elif op == _MESSAGE:
                cid, t = _u(data, body, 2), _u(data, body + 6, 8)
                self._pending.append((cid, t, bytes(data[body + 22:end])))
                for entry in self._open:
                    entry[2] = t
                self._open = []
                self._last_t = t
            elif op == _CHUNK:
                self._chunk(data, body, end, damage)
        except (UnicodeDecodeError, IndexError, struct.error) as err:
            self._damage(damage, f'a damaged record at byte {body - 9} ({err})')

    def _chunk(self, data, body, end, damage):
        t_start, t_end = _u(data, body, 8), _u(data, body + 8, 8)
        size, crc = _u(data, body + 16, 8), _u(data, body + 24, 4)
        comp, p = _string(data, body + 28)
        n = _u(data, p, 8)
        recs = p + 8
        where = f'chunk at byte {body - 9}'
        if recs + n != end:
            self._damage(damage, f'the {where} (inconsistent lengths)', t_start, t_end)
            return
        if comp == '':
            inner = bytes(data[recs:end])
            if crc and zlib.crc32(inner) != crc:
                self._damage(damage, f'the {where} failed its CRC: its messages kept '
                             'unverified', t_start, t_end)
            self._walk(inner, 0, len(inner), damage, top=False)
            return
        try:
            if comp == 'zstd':
                import zstandard
                inner = zstandard.ZstdDecompressor().decompress(
                    bytes(data[recs:end]), max_output_size=min(size, MAX_CHUNK_BYTES))
            elif comp == 'lz4':
                import lz4.frame
                inner = lz4.frame.decompress(bytes(data[recs:end]))
            else:
                raise ValueError(f'unknown compression {comp!r}')
            if len(inner) != size or (crc and zlib.crc32(inner) != crc):
                raise ValueError('CRC or size mismatch')
        except Exception as err:  # noqa: B902 - any decompression failure: the chunk is lost
            self._damage(damage, f'the {comp} {where} ({err})', t_start, t_end)
            return
        self._walk(inner, 0, len(inner), damage, top=False)


class Db3SalvageReader(_Salvaged):
    """Every readable row of a rosbag2 SQLite file (``messages`` looked up one row id at a
    time, so rows on intact pages are kept where the table's scan would stop).

    rosbag2 numbers messages 1, 2, 3, ...: every id below the last one found that does
    not read (an error, or no row) is reported.  ``expected`` (metadata.yaml's count, or
    the table's largest id where that reads) bounds the walk, never beyond what the file's
    size can hold; without it the walk ends :attr:`GAP` ids after the last row found.
    """

    #: Row ids tried past the last one found before the walk stops.
    GAP = 5000
    #: A cut file is padded to the size its header gives, at most this many times its own.
    MAX_PAD = 8

    def __init__(self, path: Path, expected: int | None = None):
        super().__init__()
        self.path, self.expected = Path(path), expected

    def open(self):
        import tempfile
        data = self.path.read_bytes()
        page = int.from_bytes(data[16:18], 'big') if len(data) >= 100 else 0
        page = 65536 if page == 1 else page
        pages = int.from_bytes(data[28:32], 'big') if len(data) >= 100 else 0
        damage, conns = [], {}
        if page and pages and len(data) < page * pages:
            if page * pages > self.MAX_PAD * len(data):
                raise OSError(f'its header gives {pages} pages of {page} bytes, more than '
                              f'{self.MAX_PAD} times the file: not a cut log')
            # A cut file: SQLite refuses one shorter than its header says.  A copy padded
            # with zeros opens, and every row on a page that is still there reads.
            damage.append([f'the end of the file (cut at byte {len(data)} of '
                           f'{page * pages})', None, None])
            data = data + bytes(page * pages - len(data))
        self._cap = len(data) // 4 + 1          # no file holds more rows than this
        with tempfile.TemporaryDirectory() as tmp:
            copy = Path(tmp) / 'salvage.db3'
            copy.write_bytes(data)
            self._read(copy, damage, conns)
        self.connections = list({c.topic: c for c in conns.values()}.values())
        self._finish([d for d in damage if d[0]])

    def _read(self, path, damage, conns):
        try:
            self._rows(path, damage, conns)
        except sqlite3.Error as err:
            raise OSError(f'not a readable SQLite file: {err}') from err

    def _rows(self, path, damage, conns):
        con = sqlite3.connect(f'file:{path}?mode=ro&immutable=1', uri=True)
        try:
            try:
                for tid, name, msgtype in con.execute('SELECT id, name, type FROM topics'):
                    conns[tid] = _Conn(name, msgtype)
            except sqlite3.DatabaseError as err:
                raise OSError(f'no readable topics table: {err}') from err
            limit = self.expected
            if not limit:
                try:
                    limit = con.execute('SELECT max(id) FROM messages').fetchone()[0]
                except sqlite3.DatabaseError:
                    limit = None
            limit = min(int(limit or 0), self._cap)
            rid, last_found, gap_from, prev_t = 0, 0, None, None
            while rid < limit or rid - last_found < self.GAP:
                rid += 1
                try:
                    row = con.execute('SELECT topic_id, timestamp, data FROM messages '
                                      'WHERE id = ?', (rid,)).fetchone()
                except sqlite3.DatabaseError:
                    row = None
                if row is None:
                    gap_from = rid if gap_from is None else gap_from
                    continue
                last_found = rid
                if gap_from is not None:
                    damage.append([f'unreadable or missing rows {gap_from}-{rid - 1}',
                                   prev_t, row[1]])
                    gap_from = None
                conn = conns.get(row[0])
                if conn is None:
                    self.damaged_messages += 1
                else:
                    self._keep(conn, row[1], row[2])
                prev_t = row[1]
            if gap_from is not None and gap_from <= limit:
                damage.append([f'unreadable or missing rows {gap_from}-{limit}', prev_t, None])
        finally:
            con.close()
