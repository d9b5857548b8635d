"""The CDR bytes of the messages that cross the graph every sample, packed and read with struct.

Building a rosidl Python message field by field, and rclpy's conversion of it to and from CDR,
cost more than the estimator's step: 26 µs to read an Exchange, 21 µs to write one, 18 µs to
read a TwistStamped. At 500 Hz, with four robots and the bridge on two cores, that is the
margin between keeping up and losing samples. So the nodes take and publish raw CDR (rclpy's
`raw=True` and `publish(bytes)`) through the layouts here: a few µs each.

Plain XCDR1, what rmw_fastrtps writes: a 4-byte encapsulation header, then each primitive
aligned to its own size (8 at most) counted from the end of that header; a sequence is a uint32
count, then its elements (aligned only when there are any). Only little-endian bytes are read
here; `decode` returns None for anything else, and the caller falls back to rclpy.
"""
import itertools
import struct

_LITTLE = b"\x00\x01\x00\x00"
_SIZE = {"I": 4, "i": 4, "Q": 8, "q": 8, "d": 8}

# Kinds: a struct code ("I", "i", "Q", "q", "d"), "2d" ... "9d" for fixed arrays of float64,
# "time" for a builtin_interfaces/Time (int32 sec, uint32 nanosec, as integer ns), "string",
# "I[]" / "d[]" / "string[]" for sequences (returned as tuples), and "bytes" for a uint8[]
# (returned as bytes).
_NS = 1_000_000_000
_VARIABLE = ("string", "I[]", "d[]", "string[]", "bytes")


def _codes(kind: str) -> str:
    if kind == "time":
        return "iI"
    if kind[0].isdigit():
        return "d" * int(kind[0])
    return kind


def _fixed(kind: str, pos: int) -> tuple[str, int]:
    """A fixed-size field's struct format at data offset pos, its padding first, and the
    offset after it."""
    codes = _codes(kind)
    size = _SIZE[codes[0]]
    pad = -pos % size
    return "x" * pad + codes, pos + pad + size * len(codes)


_SCALAR, _SLICE, _TIME, _TEXT = range(4)
_SHAPES_KEPT = 64          # per layout; a run's messages have a handful


class _Whole(struct.Struct):
    """One shape of a layout as one struct: its format, the positions of its counts in the
    unpacked values (to check a buffer against the shape), and how to rebuild each field."""

    def __init__(self, kinds, shape: tuple[int, ...]):
        fmt, pos, index, lengths = "<", 0, 0, iter(shape)
        counts, plan = [], []
        for kind in kinds:
            if kind in _VARIABLE:
                n = next(lengths)
                pad = -pos % 4
                fmt += "x" * pad + "I"
                pos += pad + 4
                counts.append((index, n))
                index += 1
                if kind == "string":
                    fmt += f"{n}s"
                    pos += n
                    plan.append((_TEXT, index, n))
                    index += 1
                else:
                    if n:
                        size = _SIZE[kind[0]]
                        pad = -pos % size
                        fmt += "x" * pad + f"{n}{kind[0]}"
                        pos += pad + size * n
                    plan.append((_SLICE, index, index + n))
                    index += n
                continue
            part, pos = _fixed(kind, pos)
            fmt += part
            width = len(_codes(kind))
            if kind == "time":
                plan.append((_TIME, index, index + 2))
            elif kind[0].isdigit():
                plan.append((_SLICE, index, index + width))
            else:
                plan.append((_SCALAR, index, index + 1))
            index += width
        super().__init__(fmt)
        self.counts = tuple(counts)
        self.plan = tuple(plan)


class Layout:
    """One message type's field kinds, in order; decode and encode its little-endian CDR."""

    def __init__(self, *kinds: str):
        self._kinds = kinds
        self._segments = self._split(kinds)
        self._structs: dict[tuple[int, int], struct.Struct] = {}
        # The whole message as one struct, per shape (the lengths of its variable fields): a
        # robot's messages keep one shape for a run, and one pack or unpack of all fields took
        # half the time of one per run of fields. Not for string[] (JointState's names), nor
        # for bytes (a batch's data, of a new length every time).
        self._flat = "string[]" not in kinds and "bytes" not in kinds
        self._whole: dict[tuple[int, ...], _Whole] = {}
        self._by_size: dict[int, _Whole] = {}       # the shape last read at each size

    @staticmethod
    def _split(kinds):
        """Runs of fixed-size fields, each followed by the variable field (or the end) after it."""
        segments, run = [], []
        for kind in kinds:
            if kind in _VARIABLE:
                segments.append((tuple(run), kind))
                run = []
            else:
                run.append(kind)
        segments.append((tuple(run), None))
        return segments

    def _struct(self, index: int, offset: int) -> struct.Struct:
        """The struct of segment `index` starting at data offset `offset` (alignment depends on
        offset mod 8 only)."""
        key = (index, offset % 8)
        found = self._structs.get(key)
        if found is None:
            fmt, pos = "<", offset
            for kind in self._segments[index][0]:
                part, pos = _fixed(kind, pos)
                fmt += part
            found = self._structs[key] = struct.Struct(fmt)
        return found

    def decode(self, buf, exact: bool = False) -> list | None:
        """The field values in order, or None if buf is not little-endian CDR of this layout
        (exact: nor when bytes are left after its last field)."""
        if bytes(buf[:4]) != _LITTLE:
            return None
        if self._flat:
            known = self._by_size.get(len(buf))
            if known is not None and not (exact and len(buf) - 4 != known.size):
                try:
                    out = self._decode_whole(known, buf)
                except (struct.error, UnicodeDecodeError, IndexError):
                    out = None
                if out is not None:
                    return out
        try:
            out, end = self._decode(memoryview(buf)[4:])
        except (struct.error, UnicodeDecodeError, IndexError):
            return None
        if exact and end != len(buf) - 4:
            return None
        if self._flat:
            self._by_size[len(buf)] = self._whole_struct(self._shape(out))
        return out

    def _shape(self, values) -> tuple[int, ...]:
        """The lengths of the variable fields: a string's in bytes with its NUL, a sequence's
        in elements."""
        shape = []
        for kind, value in zip(self._kinds, values):
            if kind == "string":
                shape.append(len(value.encode()) + 1)
            elif kind in _VARIABLE:
                shape.append(len(value))
        return tuple(shape)

    def _whole_struct(self, shape: tuple[int, ...]) -> "_Whole":
        found = self._whole.get(shape)
        if found is None:
            if len(self._whole) >= _SHAPES_KEPT:      # a stream of ever new shapes: start again
                self._whole.clear()
                self._by_size.clear()
            found = self._whole[shape] = _Whole(self._kinds, shape)
        return found

    @staticmethod
    def _decode_whole(whole: "_Whole", buf) -> list | None:
        """Decoded with the struct of a shape seen before at this size, or None if the counts
        in buf are not that shape's."""
        if len(buf) - 4 < whole.size:
            return None
        flat = whole.unpack_from(buf, 4)
        for i, n in whole.counts:
            if flat[i] != n:
                return None
        out = []
        append = out.append
        for op, i, j in whole.plan:
            if op == _SCALAR:
                append(flat[i])
            elif op == _SLICE:
                append(flat[i:j])
            elif op == _TIME:
                append(flat[i] * _NS + flat[i + 1])
            else:
                append(flat[i][:-1].decode() if j else "")
        return out

    def _decode(self, data) -> tuple[list, int]:
        """The field values, and the data offset after the last."""
        out, pos = [], 0
        for index, (run, variable) in enumerate(self._segments):
            s = self._struct(index, pos)
            values = s.unpack_from(data, pos)
            pos += s.size
            self._collect(run, values, out)
            if variable is None:
                break
            pos += -pos % 4
            (count,) = struct.unpack_from("<I", data, pos)
            pos += 4
            if variable == "string":
                out.append(bytes(data[pos:pos + count - 1]).decode() if count else "")
                pos += count
            elif variable == "string[]":
                texts = []
                for _ in range(count):
                    pos += -pos % 4
                    (length,) = struct.unpack_from("<I", data, pos)
                    texts.append(bytes(data[pos + 4:pos + 3 + length]).decode() if length else "")
                    pos += 4 + length
                out.append(tuple(texts))
            elif variable == "bytes":
                if pos + count > len(data):
                    raise IndexError("uint8[] beyond the buffer")
                out.append(bytes(data[pos:pos + count]))
                pos += count
            else:
                code = variable[0]
                if count:
                    size = _SIZE[code]
                    pos += -pos % size
                    out.append(struct.unpack_from(f"<{count}{code}", data, pos))
                    pos += size * count
                else:
                    out.append(())
        return out, pos

    @staticmethod
    def _collect(run, values, out) -> None:
        i = 0
        for kind in run:
            if kind[0].isdigit():
                width = int(kind[0])
                out.append(values[i:i + width])
                i += width
            elif kind == "time":
                out.append(values[i] * _NS + values[i + 1])
                i += 2
            else:
                out.append(values[i])
                i += 1

    def encode(self, values) -> bytes:
        """CDR bytes for the field values in order (fixed arrays and sequences as sequences)."""
        if not self._flat:
            return self._encode(values)
        flat, shape = [], []
        for kind, value in zip(self._kinds, values):
            if kind in _VARIABLE:
                if kind == "string":
                    value = value.encode() + b"\x00"
                    shape.append(len(value))
                    flat.append(len(value))
                    flat.append(value)
                else:
                    shape.append(len(value))
                    flat.append(len(value))
                    flat.extend(value)
            elif kind == "time":
                flat.extend(divmod(value, _NS))
            elif kind[0].isdigit():
                flat.extend(value)
            else:
                flat.append(value)
        return _LITTLE + self._whole_struct(tuple(shape)).pack(*flat)

    def _encode(self, values) -> bytes:
        """encode, a run of fixed fields at a time."""
        parts, pos, it = [_LITTLE], 0, iter(values)
        for index, (run, variable) in enumerate(self._segments):
            s = self._struct(index, pos)
            flat = []
            for kind in run:
                value = next(it)
                if kind[0].isdigit():
                    flat.extend(value)
                elif kind == "time":
                    flat.extend(divmod(value, _NS))
                else:
                    flat.append(value)
            parts.append(s.pack(*flat))
            pos += s.size
            if variable is None:
                break
            value = next(it)
            pad = -pos % 4
            if variable == "string":
                text = value.encode() + b"\x00"
                parts.append(b"\x00" * pad + struct.pack("<I", len(text)) + text)
                pos += pad + 4 + len(text)
            elif variable == "string[]":
                parts.append(b"\x00" * pad + struct.pack("<I", len(value)))
                pos += pad + 4
                for item in value:
                    text = item.encode() + b"\x00"
                    inner = -pos % 4
                    parts.append(b"\x00" * inner + struct.pack("<I", len(text)) + text)
                    pos += inner + 4 + len(text)
            elif variable == "bytes":
                parts.append(b"\x00" * pad + struct.pack("<I", len(value)) + value)
                pos += pad + 4 + len(value)
            else:
                count, code = len(value), variable[0]
                head = b"\x00" * pad + struct.pack("<I", count)
                pos += pad + 4
                if count:
                    size = _SIZE[code]
                    inner = -pos % size
                    head += b"\x00" * inner + struct.pack(f"<{count}{code}", *value)
                    pos += inner + size * count
                parts.append(head)
        return b"".join(parts)


HEADER = ("time", "string")
TWIST_STAMPED = Layout(*HEADER, "3d", "3d")
WRENCH_STAMPED = Layout(*HEADER, "3d", "3d")
AGENT_INPUT = Layout(*HEADER, "3d", "3d", "d")
POSE_STAMPED = Layout(*HEADER, "3d", "4d")
JOINT_STATE = Layout(*HEADER, "string[]", "d[]", "d[]", "d[]")
EXCHANGE = Layout(*HEADER, "I", "Q", "I", "2d", "2d", "d", "I[]", "d[]", "d[]", "I", "I", "I[]", "d[]", "2d", "d",
                  "I", "I", "q", "I[]", "d", "I[]", "I", "I", "I", "I", "I", "d[]", "q")
LOAD_ESTIMATE = Layout(*HEADER, "I", "d", "d", "3d", "3d", "d", "3d", "Q", "I", "I", "I", "d", "d", "d", "I", "I",
                       "2d", "2d", "d", "I", "I", "I", "I", "I", "d", "I")
# Its first fields, up to `sample`: all a recorder needs to pace and time a run.
LOAD_ESTIMATE_HEAD = Layout(*HEADER, "I", "d", "d", "3d", "3d", "d", "3d", "Q")


# rospo_msgs/RecordedBatch: string[] topics, uint32[] ends, uint8[] data
RECORDED_BATCH = Layout("string[]", "I[]", "bytes")


def batch_bytes(topics, parts) -> bytes:
    """CDR of a RecordedBatch carrying `parts` (each a message's CDR bytes) of `topics`."""
    return RECORDED_BATCH.encode((topics, list(itertools.accumulate(map(len, parts))), b"".join(parts)))


def batch_parts(raw) -> list | None:
    """[(topic, message CDR bytes)] of a RecordedBatch, or None if raw is not little-endian CDR
    of one (or its counts disagree)."""
    values = RECORDED_BATCH.decode(raw, exact=True)
    if values is None:
        return None
    topics, ends, blob = values
    if len(ends) != len(topics) or (ends and ends[-1] != len(blob)) or any(
            b < a for a, b in zip((0,) + ends, ends)):
        return None
    return [(topic, blob[a:b]) for topic, a, b in zip(topics, (0,) + ends[:-1], ends)]
