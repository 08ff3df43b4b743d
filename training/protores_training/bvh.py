"""BVH motion capture: a vectorised reader (the writer and data model are the runtime's,
:mod:`protores.bvh`, re-exported here).

The reader accepts the BVH found in the wild: any channel order, position channels on
any joint (Bandai puts 6 channels on every joint), End Sites, CRLF or LF line endings
(mixed too), tabs and repeated spaces. The MOTION block is parsed by numpy in one call
per file; the per-line value count is checked with array operations, so a wrong count
or a non-numeric value is reported with its line number.

Semantics (the BVH convention, used throughout ProtoRes):

* A node's local transform is a translation followed by a rotation:
  ``p_parent = t + R @ p_local``.
* ``t`` is the node's ``OFFSET``, except that a component with a position channel
  takes the channel's value instead (Bandai's Hips: its ``OFFSET`` is not its position).
* ``R`` is the product of the rotation channels in the order listed:
  ``Zrotation Xrotation Yrotation`` means ``R = Rz @ Rx @ Ry`` (degrees in the file).
* End Sites carry an ``OFFSET`` only (identity rotation).

Values stay in file units (centimetres for the shared datasets); callers scale
translations to metres. Right-handed, Y up, matrices act on column vectors.
"""
from __future__ import annotations

import math
import re
import warnings
from pathlib import Path
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np
import torch

from protores.bvh import BvhError, BvhMotion, BvhNode, format_bvh, motion_from_pose, write_bvh
from protores.rotations import axis_rotation, euler_to_matrix

__all__ = [
    "BvhError",
    "BvhNode",
    "BvhMotion",
    "read_bvh",
    "parse_bvh",
    "write_bvh",
    "format_bvh",
    "motion_from_pose",
    "local_translations",
    "local_rotation_matrices",
]

_CHANNEL_RE = re.compile(r"^([XYZ])(position|rotation)$", re.IGNORECASE)
_KEYWORDS = {"JOINT", "END", "OFFSET", "CHANNELS", "{", "}", "MOTION", "ROOT"}


# ---------------------------------------------------------------------- reading
def _tokenize_header(text: str) -> List[Tuple[str, int]]:
    """Whitespace tokens of the header with their 1-based line numbers."""
    tokens = []
    for line_no, line in enumerate(text.split("\n"), start=1):
        tokens.extend((tok, line_no) for tok in line.split())
    return tokens


class _HeaderParser:
    """Recursive-descent parser for HIERARCHY ... MOTION / Frames / Frame Time."""

    def __init__(self, tokens: List[Tuple[str, int]], source: str, last_line: int):
        self.tokens, self.pos, self.source, self.last_line = tokens, 0, source, last_line
        self.nodes: List[BvhNode] = []

    def error(self, message: str, line: Optional[int] = None) -> BvhError:
        if line is None:
            line = self.tokens[self.pos][1] if self.pos < len(self.tokens) else self.last_line
        return BvhError(f"{self.source}:{line}: {message}")

    def peek(self) -> Optional[str]:
        return self.tokens[self.pos][0] if self.pos < len(self.tokens) else None

    def take(self, what: str) -> Tuple[str, int]:
        if self.pos >= len(self.tokens):
            raise self.error(f"file ends early: expected {what} (truncated file?)")
        token = self.tokens[self.pos]
        self.pos += 1
        return token

    def expect(self, keyword: str) -> int:
        token, line = self.take(repr(keyword))
        if token.upper() != keyword.upper():
            raise self.error(f"expected {keyword!r}, found {token!r}", line)
        return line

    def number(self, what: str) -> float:
        token, line = self.take(what)
        try:
            value = float(token)
        except ValueError:
            raise self.error(f"{what}: {token!r} is not a number", line) from None
        if not math.isfinite(value):
            raise self.error(f"{what}: {token!r} is not finite", line)
        return value

    def parse_node(self, parent: int, is_end_site: bool, name: str, line: int) -> None:
        index = len(self.nodes)
        node = BvhNode(name=name, parent=parent, offset=np.zeros(3), is_end_site=is_end_site, line=line)
        self.nodes.append(node)
        self.expect("{")
        seen_offset = False
        while True:
            token = self.peek()
            if token is None:
                raise self.error(f"file ends inside {name!r} (truncated file?)")
            upper = token.upper()
            if token == "}":
                self.pos += 1
                break
            if upper == "OFFSET":
                self.pos += 1
                node.offset = np.array([self.number(f"OFFSET of {name!r}") for _ in range(3)])
                seen_offset = True
            elif upper == "CHANNELS":
                _, ch_line = self.take("CHANNELS")
                if is_end_site:
                    raise self.error("an End Site cannot have CHANNELS", ch_line)
                count_token, count_line = self.take("channel count")
                if not count_token.isdigit():
                    raise self.error(f"CHANNELS of {name!r}: count {count_token!r} is not an integer", count_line)
                count = int(count_token)
                names = []
                # Channel names run until the count is reached or the next keyword.
                while (
                    len(names) < count
                    and self.pos < len(self.tokens)
                    and self.tokens[self.pos][0].upper() not in _KEYWORDS
                ):
                    names.append(self.take("channel name")[0])
                extra = 0  # channel names beyond the count, so the message can say how many
                while self.pos + extra < len(self.tokens) and _CHANNEL_RE.match(self.tokens[self.pos + extra][0]):
                    extra += 1
                listed = len(names) + extra
                if listed != count:
                    raise self.error(f"CHANNELS of {name!r} says {count} channels but lists {listed}", count_line)
                node.channels = [self._channel_name(n, name, count_line) for n in names]
                if len(set(c.lower() for c in node.channels)) != len(node.channels):
                    raise self.error(f"CHANNELS of {name!r} repeats a channel", count_line)
            elif upper == "JOINT":
                _, j_line = self.take("JOINT")
                child_name, _ = self.take("joint name")
                self.parse_node(index, False, child_name, j_line)
            elif upper == "END":
                _, e_line = self.take("End")
                site, _ = self.take("Site")
                if site.upper() != "SITE":
                    raise self.error(f"expected 'End Site', found 'End {site}'", e_line)
                self.parse_node(index, True, "End Site", e_line)
            else:
                raise self.error(f"unexpected {token!r} inside {name!r}")
        if not seen_offset:
            raise self.error(f"{name!r} has no OFFSET", line)

    def _channel_name(self, token: str, joint: str, line: int) -> str:
        match = _CHANNEL_RE.match(token)
        if not match:
            raise self.error(f"CHANNELS of {joint!r}: unknown channel {token!r}", line)
        return match.group(1).upper() + match.group(2).lower()

    def parse(self) -> Tuple[List[BvhNode], int, float]:
        self.expect("HIERARCHY")
        self.expect("ROOT")
        _, root_line = self.tokens[self.pos - 1]
        root_name, _ = self.take("root name")
        self.parse_node(-1, False, root_name, root_line)
        if self.peek() is not None and self.peek().upper() == "ROOT":
            raise self.error("more than one ROOT is not supported")
        self.expect("MOTION")
        token, line = self.take("'Frames:'")
        if token.upper() == "FRAMES:":
            count_token, line = self.take("frame count")
        elif token.upper() == "FRAMES":
            self.expect(":")
            count_token, line = self.take("frame count")
        else:
            raise self.error(f"expected 'Frames:', found {token!r}", line)
        if not count_token.isdigit():
            raise self.error(f"frame count {count_token!r} is not a non-negative integer", line)
        self.expect("Frame")
        token, line = self.take("'Time:'")
        if token.upper() != "TIME:":
            raise self.error(f"expected 'Frame Time:', found 'Frame {token}'", line)
        frame_time = self.number("Frame Time")
        if frame_time <= 0:
            raise self.error(f"Frame Time must be positive, got {frame_time}", line)
        return self.nodes, int(count_token), frame_time


_FRAME_TIME_RE = re.compile(rb"Frame\s+Time\s*:[^\n\r]*(\r\n|\n|\r)", re.IGNORECASE)


def _split_header(data: bytes, source: str) -> Tuple[str, int, bytes]:
    """Header text, the number of lines it spans, and the raw MOTION data bytes."""
    match = _FRAME_TIME_RE.search(data)
    if match is None:
        # No data block at all: let the header parser say what is missing and where.
        return data.decode("latin-1"), data.count(b"\n") + 1, b""
    header = data[: match.end()]
    return header.decode("latin-1"), header.count(b"\n"), data[match.end():]


def _line_token_counts(block: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """For a data block as uint8, the number of tokens on each line and line starts.

    Lines end at ``\\n`` (a lone ``\\r`` also counts as whitespace inside a line, which is
    how CRLF is handled). Fully vectorised.
    """
    newline = block == 10
    space = block <= 32
    starts = np.flatnonzero(~space[1:] & space[:-1]) + 1
    if block.size and not space[0]:
        starts = np.concatenate(([0], starts))
    newline_positions = np.flatnonzero(newline)
    line_of_token = np.searchsorted(newline_positions, starts)
    num_lines = newline_positions.size + 1
    counts = np.bincount(line_of_token, minlength=num_lines)
    line_starts = np.concatenate(([0], newline_positions + 1))
    return counts, line_starts


def _first_bad_token(line_text: str) -> Optional[str]:
    for token in line_text.split():
        try:
            if not math.isfinite(float(token)):
                return token
        except ValueError:
            return token
    return None


def _parse_motion(block_bytes: bytes, frames: int, channels: int, first_line: int, source: str) -> np.ndarray:
    """The MOTION values ``(frames, channels)`` float64, with errors naming the line."""
    block = np.frombuffer(block_bytes, dtype=np.uint8)
    counts, line_starts = _line_token_counts(block)
    data_lines = np.flatnonzero(counts > 0)
    wrong = data_lines[counts[data_lines] != channels]
    if wrong.size:
        bad = int(wrong[0])
        found = int(counts[bad])
        hint = " (truncated file?)" if bad == data_lines[-1] and found < channels else ""
        raise BvhError(
            f"{source}:{first_line + bad}: frame has {found} values, the hierarchy declares"
            f" {channels} channels{hint}"
        )
    if data_lines.size < frames:
        line = first_line + (int(data_lines[-1]) + 1 if data_lines.size else 0)
        raise BvhError(
            f"{source}:{line}: file ends after {data_lines.size} frames but its header says"
            f" Frames: {frames} (truncated file?)"
        )
    if data_lines.size > frames:
        line = first_line + int(data_lines[frames])
        raise BvhError(
            f"{source}:{line}: more frame lines ({data_lines.size}) than the header's Frames: {frames}"
        )
    text = block_bytes.decode("latin-1")
    with warnings.catch_warnings():
        # At a non-numeric token numpy 1.x warns and stops, numpy 2.x raises; either way
        # the slow path below finds the line to report.
        warnings.simplefilter("ignore")
        try:
            values = np.fromstring(text, dtype=np.float64, sep=" ") if frames else np.zeros(0)
        except ValueError:
            values = np.zeros(0)
    if values.size != frames * channels or not np.all(np.isfinite(values)):
        # Slow path, only on error: find the first line with a bad token.
        for index in data_lines:
            start = int(line_starts[index])
            end = int(line_starts[index + 1]) if index + 1 < line_starts.size else len(text)
            token = _first_bad_token(text[start:end])
            if token is not None:
                raise BvhError(f"{source}:{first_line + int(index)}: {token!r} is not a finite number")
        raise BvhError(f"{source}: MOTION data could not be parsed")  # pragma: no cover
    return values.reshape(frames, channels)


def parse_bvh(data: Union[bytes, str], source: str = "<bvh>") -> BvhMotion:
    """Parse BVH text (``bytes`` or ``str``); errors name ``source`` and the line."""
    if isinstance(data, str):
        data = data.encode("latin-1", errors="replace")
    if data.startswith(b"\xef\xbb\xbf"):  # a UTF-8 byte-order mark some editors add
        data = data[3:]
    if b"\n" not in data and b"\r" in data:  # old Mac line endings: CR only
        data = data.replace(b"\r", b"\n")
    header_text, header_lines, block = _split_header(data, source)
    tokens = _tokenize_header(header_text)
    if not tokens:
        raise BvhError(f"{source}:1: empty file")
    parser = _HeaderParser(tokens, source, header_text.count("\n") + 1)
    nodes, frames, frame_time = parser.parse()
    if parser.pos != len(tokens):  # pragma: no cover - the regex split makes this unreachable
        raise parser.error("unexpected text after 'Frame Time:'")
    channels = sum(len(n.channels) for n in nodes)
    if channels == 0:
        raise BvhError(f"{source}: the hierarchy has no channels")
    values = _parse_motion(block, frames, channels, header_lines + 1, source)
    return BvhMotion(nodes=nodes, frame_time=frame_time, values=values, source=source)


def read_bvh(path: Union[str, Path]) -> BvhMotion:
    """Read a BVH file (see :func:`parse_bvh`)."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BvhError(f"{path}: cannot read ({exc.strerror})") from None
    return parse_bvh(data, source=str(path))


# ---------------------------------------------------------------------- channels → transforms
def local_translations(motion: BvhMotion, scale: float = 1.0) -> np.ndarray:
    """``(F, N, 3)`` float64 local translation of every node, times ``scale``.

    ``OFFSET`` components are replaced by position channels where the node has them.
    """
    frames, num_nodes = motion.num_frames, len(motion.nodes)
    offsets = np.stack([n.offset for n in motion.nodes])
    translations = np.broadcast_to(offsets, (frames, num_nodes, 3)).copy()
    for index, (node, columns) in enumerate(zip(motion.nodes, motion.channel_columns())):
        for k, channel in enumerate(node.channels):
            if channel.endswith("position"):
                translations[:, index, "XYZ".index(channel[0])] = motion.values[:, columns.start + k]
    return translations * scale


def local_rotation_matrices(motion: BvhMotion, nodes: Optional[Sequence[int]] = None) -> torch.Tensor:
    """``(F, len(nodes), 3, 3)`` float64 local rotations of the given nodes (all if None).

    The rotation channels multiply in the order listed (``R = R_c0 @ R_c1 @ R_c2``).
    Nodes with the same three-axis order are converted together in one call.
    """
    if nodes is None:
        nodes = range(len(motion.nodes))
    nodes = list(nodes)
    columns = motion.channel_columns()
    values = torch.from_numpy(motion.values)
    out = torch.eye(3, dtype=torch.float64).repeat(motion.num_frames, len(nodes), 1, 1)
    groups = {}
    for slot, index in enumerate(nodes):
        node = motion.nodes[index]
        rot = [(columns[index].start + k, c[0]) for k, c in enumerate(node.channels) if c.endswith("rotation")]
        if not rot:
            continue
        order = "".join(axis for _, axis in rot)
        if len(order) == 3:
            groups.setdefault(order, []).append((slot, [col for col, _ in rot]))
        else:  # one or two rotation channels: multiply them directly
            matrix = out[:, slot]
            for col, axis in rot:
                matrix = matrix @ axis_rotation(axis, values[:, col] * (math.pi / 180.0))
            out[:, slot] = matrix
    for order, members in groups.items():
        slots = [s for s, _ in members]
        cols = torch.tensor([c for _, c in members])  # (G, 3)
        angles = values[:, cols]  # (F, G, 3)
        out[:, slots] = euler_to_matrix(angles, order, degrees=True)
    return out
