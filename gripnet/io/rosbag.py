"""ROS 2 bags (rosbag2) of pressure maps, with an optional audio track, read and written.

Gloves driven from ROS publish one pressure map per message. Three message types are read:

* ``sensor_msgs/msg/Image`` with encoding ``32FC1`` (float32), ``mono16`` / ``16UC1``
  (uint16) or ``mono8`` / ``8UC1`` (uint8). ``is_bigendian`` and ``step`` (row padding) are
  honoured; frames keep the dtype they were published in.
* ``sensor_msgs/msg/CompressedImage`` in ``png`` format (``png``, ``mono16; png compressed``,
  as ``image_transport`` writes it): one channel of 8 or 16 bits. JPEG is lossy and refused.
* ``std_msgs/msg/Float32MultiArray`` whose ``layout.dim`` has two entries, rows then cols.
  ``layout.data_offset`` is honoured, and cell ``(i, j)`` is read at
  ``data_offset + dim[1].stride * i + j`` as the message's documentation defines it; a zero
  ``dim[1].stride`` (many publishers leave strides unset) means rows are packed.

Timestamps: ``Image`` and ``CompressedImage`` frames are timed by ``header.stamp``, the sensor's capture time, unless
every message carries the same stamp (a publisher that never sets it), in which case the
frames fall back to the bag's receive timestamps, with a warning. ``Float32MultiArray`` has no
header, so its frames always use the receive timestamps. Times are seconds from the first frame
and the frame rate is estimated from the median frame interval. Frames stay in the order the bag stores them
(receive order); time going backwards is reported in ``warnings``, not reordered.

Audio (optional) is read from ``std_msgs/msg/Float32MultiArray`` chunks of mono samples,
concatenated in bag order (gaps between chunks are not filled). The sample rate is the first
message's ``layout.dim[0].label`` written ``rate=<Hz>`` (as :func:`write_rosbag` writes it);
without such a label it is estimated as the samples of all chunks but the last divided by the
time from the first chunk to the last, which needs two chunks at least. A chunk's receive
timestamp is taken as the time of its first sample, and the track is padded with zeros or
trimmed so that sample 0 lies at the first frame's receive timestamp, matching a recording
folder's convention that audio and frames start together. The ROS 2 typestores that rosbags
ships have no audio message types, so no other audio type is read.

Both rosbag2 storages are read, chosen by the bag's ``metadata.yaml`` (or a bare file's
suffix): MCAP, the ROS 2 default since Iron, and sqlite3. Bags are written in MCAP unless
``storage="sqlite3"`` is asked for, message ``i`` at
``start_ns + round(i * 1e9 / fps)`` with the same ``header.stamp``, through a temporary folder
so that a failed write leaves nothing behind.
"""

from __future__ import annotations

import functools
import math
import os
import re
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gripnet.atomic import atomic_dir
from gripnet.errors import LayoutError, RecordingError
from gripnet.recording import Recording
from gripnet.sensors import SensorLayout, layout_from_mask

__all__ = [
    "IMAGE",
    "FLOAT32_MULTIARRAY",
    "BagMovie",
    "read_rosbag",
    "write_rosbag",
    "write_rosbag_recording",
]

IMAGE = "sensor_msgs/msg/Image"
FLOAT32_MULTIARRAY = "std_msgs/msg/Float32MultiArray"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
FRAME_TYPES = (IMAGE, COMPRESSED_IMAGE, FLOAT32_MULTIARRAY)
WRITE_TYPES = (IMAGE, FLOAT32_MULTIARRAY)
STORAGES = ("mcap", "sqlite3")

# Image encodings (lower case, as compared) -> little-endian dtype of one cell.
_ENCODINGS: dict[str, np.dtype] = {
    "32fc1": np.dtype("<f4"),
    "mono16": np.dtype("<u2"),
    "16uc1": np.dtype("<u2"),
    "mono8": np.dtype("u1"),
    "8uc1": np.dtype("u1"),
}
_WRITE_ENCODINGS = {
    np.dtype(np.float32): "32FC1",
    np.dtype(np.uint16): "16UC1",
    np.dtype(np.uint8): "8UC1",
}

_RATE_LABEL = re.compile(r"rate\s*=\s*(\d+)")
# Audio is written in chunks of this many seconds: short enough to interleave with frames,
# long enough to keep the message count small.
AUDIO_CHUNK_S = 0.1
# An interval this many times the median one counts as a gap (frames dropped on the way).
_GAP_FACTOR = 1.5


@dataclass(frozen=True, eq=False)
class BagMovie:
    """Pressure frames read from a bag, with their times and optional audio.

    ``times_s`` are seconds from the first frame (see the module notes for which clock);
    ``mask`` marks the real sensels; ``warnings`` lists what was odd but readable.
    """

    frames: np.ndarray
    times_s: np.ndarray
    fps: float
    mask: np.ndarray
    audio: np.ndarray | None = None
    sample_rate: int | None = None
    warnings: list[str] = field(default_factory=list)
    topic_type: str = IMAGE

    @property
    def n_frames(self) -> int:
        return int(self.frames.shape[0])

    def to_recording(
        self,
        meta: dict[str, Any],
        *,
        layout: SensorLayout | None = None,
        units: str = "psi",
        name: str = "rosbag",
    ) -> Recording:
        """A :class:`Recording` of these frames; without ``layout`` one is built from ``mask``.

        The layout takes the bag's estimated fps, since that is what the frames were sampled at.
        """
        if layout is None:
            layout = layout_from_mask(self.mask, units=units, fps=self.fps, name=name)
        else:
            layout = layout.with_fps(self.fps)
        return Recording(
            frames=self.frames,
            layout=layout,
            meta=dict(meta),
            audio=self.audio,
            sample_rate=self.sample_rate,
        )


@functools.lru_cache(maxsize=1)
def typestore() -> Any:
    # Image and Float32MultiArray are the same in every ROS 2 release, so one store reads all.
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS2_HUMBLE)


# -- reading -----------------------------------------------------------------------------------


def read_rosbag(
    path: str | os.PathLike[str],
    topic: str = "/haptic_map",
    *,
    audio_topic: str | None = None,
    layout: SensorLayout | None = None,
) -> BagMovie:
    """Read the pressure maps on ``topic`` (and audio on ``audio_topic``) from a rosbag2.

    ``path`` is a bag folder (with ``metadata.yaml``) or a bare ``.db3`` / ``.mcap`` file.
    With ``layout`` the mask is the layout's (its shape must match the frames), and it gives
    the frame rate when the bag has a single frame; otherwise the mask is every cell that is
    ever non-zero, or all cells when none is.

    Raises :class:`RecordingError` naming the bag, the topic and the message index when the bag
    is missing or unreadable, a topic is absent (the message lists those present), the message
    type or encoding is not supported, a frame's shape or encoding differs from the first's, or
    the topic has no messages.
    """
    from rosbags.rosbag2 import Reader, ReaderError

    path = Path(path)
    if not path.exists():
        raise RecordingError(f"{path}: rosbag not found")
    store = typestore()
    warnings: list[str] = []
    try:
        with Reader(path) as reader:
            topics = reader.topics
            msgtype, conns = _topic_messages(topics, path, topic, "pressure")
            if msgtype not in FRAME_TYPES:
                raise RecordingError(
                    f"{path}: topic {topic!r} carries {msgtype}; expected "
                    f"{', '.join(FRAME_TYPES[:-1])} or {FRAME_TYPES[-1]}"
                )
            frames, recv_ns, stamp_ns = _read_frames(reader, conns, store, path, topic, msgtype)
            audio_chunks: list[tuple[int, np.ndarray, str | None]] = []
            if audio_topic is not None:
                audio_type, audio_conns = _topic_messages(topics, path, audio_topic, "audio")
                if audio_type != FLOAT32_MULTIARRAY:
                    raise RecordingError(
                        f"{path}: audio topic {audio_topic!r} carries {audio_type}; expected {FLOAT32_MULTIARRAY}"
                    )
                audio_chunks = _read_audio_chunks(reader, audio_conns, store, path, audio_topic)
    except (ReaderError, OSError, *_storage_errors()) as exc:  # type: ignore[misc]
        raise RecordingError(f"{path}: not a readable rosbag2 ({exc})") from None

    if stamp_ns is not None and (stamp_ns.size == 1 or np.any(stamp_ns != stamp_ns[0])):
        times_ns, clock = stamp_ns, "header.stamp"
    else:
        if stamp_ns is not None:
            warnings.append(
                f"{path}: topic {topic!r}: header.stamp is {int(stamp_ns[0])} ns on every message "
                "(unset?); frames are timed by the bag's receive timestamps"
            )
        times_ns, clock = recv_ns, "receive timestamp"
    times_s, fps = _times_and_fps(times_ns, path, topic, clock, layout, warnings)

    mask = _mask(frames, layout, path, topic)
    audio = rate = None
    if audio_topic is not None:
        audio, rate = _assemble_audio(audio_chunks, int(recv_ns[0]), path, audio_topic, warnings)
    return BagMovie(
        frames=frames,
        times_s=times_s,
        fps=fps,
        mask=mask,
        audio=audio,
        sample_rate=rate,
        warnings=warnings,
        topic_type=msgtype,
    )


def _storage_errors() -> tuple[type[BaseException], ...]:
    # A database that opens but is damaged further in fails only while messages are read,
    # with the sqlite driver's own error rather than rosbags' ReaderError.
    try:
        import apsw
    except ImportError:
        return ()
    return (apsw.Error,)


def _topic_messages(
    topics: dict[str, Any], path: Path, topic: str, what: str
) -> tuple[str, list[Any]]:
    """The message type and connections of ``topic``, or an error listing the topics present."""
    if topic not in topics:
        present = ", ".join(f"{t} ({info.msgtype})" for t, info in sorted(topics.items()))
        raise RecordingError(
            f"{path}: {what} topic {topic!r} not in the bag; topics present: {present or 'none'}"
        )
    info = topics[topic]
    if info.msgtype is None:
        types = sorted({c.msgtype for c in info.connections})
        raise RecordingError(
            f"{path}: topic {topic!r} carries several message types ({', '.join(types)}); expected one"
        )
    return info.msgtype, list(info.connections)


def _messages(
    reader: Any, conns: list[Any], store: Any, msgtype: str, where: str
) -> Iterator[tuple[str, int, Any]]:
    """``(where, receive_ns, message)`` in bag order; ``where`` names the message index."""
    from rosbags.serde import SerdeError

    for i, (_conn, timestamp, raw) in enumerate(reader.messages(connections=conns)):
        at = f"{where} message {i}"
        try:
            msg = store.deserialize_cdr(raw, msgtype)
        except SerdeError as exc:
            raise RecordingError(f"{at}: cannot decode {msgtype} ({exc})") from None
        yield at, int(timestamp), msg


def _read_frames(
    reader: Any, conns: list[Any], store: Any, path: Path, topic: str, msgtype: str
) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Frames ``[T, rows, cols]``, receive times and (for Image) header stamps, in ns."""
    frames: list[np.ndarray] = []
    recv: list[int] = []
    stamps: list[int] = []
    first_kind: tuple[tuple[int, int], np.dtype] | None = None
    for where, timestamp, msg in _messages(
        reader, conns, store, msgtype, f"{path}: topic {topic!r}"
    ):
        if msgtype in (IMAGE, COMPRESSED_IMAGE):
            frame = decode_image(msg, where) if msgtype == IMAGE else decode_png(msg, where)
            stamps.append(int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec))
        else:
            frame = decode_multiarray(msg, where)
        kind = (frame.shape, frame.dtype)
        if first_kind is None:
            first_kind = kind
        elif kind != first_kind:
            raise RecordingError(
                f"{where}: frame is {frame.shape[0]}x{frame.shape[1]} {frame.dtype}, but message 0 "
                f"was {first_kind[0][0]}x{first_kind[0][1]} {first_kind[1]}; every frame must match"
            )
        frames.append(frame)
        recv.append(timestamp)
    if not frames:
        raise RecordingError(f"{path}: topic {topic!r} has no messages")
    return (
        np.stack(frames),
        np.asarray(recv, dtype=np.int64),
        np.asarray(stamps, dtype=np.int64) if msgtype != FLOAT32_MULTIARRAY else None,
    )


def decode_image(msg: Any, where: str) -> np.ndarray:
    """One ``sensor_msgs/Image`` pressure map as a 2-D array (rosbags or rospy message)."""
    encoding = str(msg.encoding)
    dtype = _ENCODINGS.get(encoding.strip().lower())
    if dtype is None:
        raise RecordingError(
            f"{where}: unsupported image encoding {encoding!r}; expected 32FC1, mono16, 16UC1, mono8 or 8UC1"
        )
    if msg.is_bigendian:
        dtype = dtype.newbyteorder(">")
    rows, cols, step = int(msg.height), int(msg.width), int(msg.step)
    row_bytes = cols * dtype.itemsize
    if rows == 0 or cols == 0:
        raise RecordingError(f"{where}: empty image ({rows}x{cols})")
    if step < row_bytes:
        raise RecordingError(
            f"{where}: step {step} is shorter than a row of {cols} {encoding} cells ({row_bytes} bytes)"
        )
    raw = msg.data
    # rosbags gives a uint8 array, rospy (ROS 1) a bytes object
    data = (
        np.frombuffer(raw, np.uint8)
        if isinstance(raw, bytes | bytearray)
        else np.asarray(raw, np.uint8)
    )
    if data.size < step * rows:
        raise RecordingError(
            f"{where}: image data holds {data.size} bytes; {rows} rows of step {step} need {step * rows}"
        )
    # Cut the row padding off before reinterpreting the bytes as cells.
    cells = np.ascontiguousarray(data[: step * rows].reshape(rows, step)[:, :row_bytes])
    return cells.view(dtype).reshape(rows, cols).astype(dtype.newbyteorder("="))


def decode_png(msg: Any, where: str) -> np.ndarray:
    """One ``sensor_msgs/CompressedImage`` pressure map in PNG format as a 2-D array."""
    fmt = str(msg.format)
    if "png" not in fmt.lower():
        raise RecordingError(
            f"{where}: CompressedImage format {fmt!r} is not png; only png maps are read "
            "(jpeg is lossy: its pressures are not the sensor's)"
        )
    import io

    from PIL import Image, UnidentifiedImageError

    raw = msg.data
    data = raw if isinstance(raw, bytes | bytearray) else np.asarray(raw, np.uint8).tobytes()
    try:
        with Image.open(io.BytesIO(data)) as img:
            if img.format != "PNG":
                raise RecordingError(f"{where}: CompressedImage data is {img.format}, not PNG")
            if img.mode not in ("L", "I;16", "I;16B", "I"):
                raise RecordingError(
                    f"{where}: PNG mode {img.mode}; expected one channel of 8 or 16 bits"
                )
            arr = np.array(img)
    except (UnidentifiedImageError, OSError, ValueError) as exc:
        if isinstance(exc, RecordingError):
            raise
        raise RecordingError(f"{where}: cannot decode the PNG data ({exc})") from None
    if arr.ndim != 2 or 0 in arr.shape:
        raise RecordingError(f"{where}: PNG is not a single-channel map (shape {arr.shape})")
    if arr.dtype.kind in "iu" and arr.dtype != np.uint8:
        if arr.min() < 0 or arr.max() > np.iinfo(np.uint16).max:
            raise RecordingError(f"{where}: PNG values outside 16 bits")
        arr = arr.astype(np.uint16)
    return arr


def decode_multiarray(msg: Any, where: str) -> np.ndarray:
    """One 2-D ``std_msgs/Float32MultiArray`` pressure map (rosbags or rospy message)."""
    dims = list(msg.layout.dim)
    if len(dims) != 2:
        raise RecordingError(
            f"{where}: Float32MultiArray layout.dim has {len(dims)} entries; expected 2 (rows, cols)"
        )
    rows, cols = int(dims[0].size), int(dims[1].size)
    if rows == 0 or cols == 0:
        raise RecordingError(f"{where}: empty array ({rows}x{cols})")
    row_stride = int(dims[1].stride) or cols
    if row_stride < cols:
        raise RecordingError(
            f"{where}: layout.dim[1].stride {row_stride} is smaller than the row length {cols}"
        )
    offset = int(msg.layout.data_offset)
    data = np.asarray(msg.data, dtype=np.float32)
    need = offset + row_stride * (rows - 1) + cols
    if data.size < need:
        raise RecordingError(
            f"{where}: data holds {data.size} values; a {rows}x{cols} array at offset {offset} with "
            f"row stride {row_stride} needs {need}"
        )
    index = offset + row_stride * np.arange(rows)[:, None] + np.arange(cols)[None, :]
    return data[index]


def _times_and_fps(
    times_ns: np.ndarray,
    path: Path,
    topic: str,
    clock: str,
    layout: SensorLayout | None,
    warnings: list[str],
) -> tuple[np.ndarray, float]:
    # Differences in integer nanoseconds first, so epoch-sized stamps lose no precision.
    rel_ns = times_ns - times_ns[0]
    times_s = rel_ns.astype(np.float64) / 1e9
    steps = np.diff(rel_ns)
    if steps.size and (steps <= 0).any():
        i = int(np.argmax(steps <= 0)) + 1
        warnings.append(
            f"{path}: topic {topic!r} message {i}: {clock} does not increase; frames kept in bag order"
        )
    positive = steps[steps > 0]
    if positive.size == 0:
        if layout is None:
            raise RecordingError(
                f"{path}: topic {topic!r}: cannot estimate the frame rate from {times_ns.size} "
                "frame(s) without distinct times; pass layout= to give it"
            )
        warnings.append(
            f"{path}: topic {topic!r}: too few timed frames to estimate the frame rate; "
            f"using the layout's {layout.fps} fps"
        )
        return times_s, float(layout.fps)
    median = float(np.median(positive))
    gaps = int(np.sum(positive > _GAP_FACTOR * median))
    if gaps:
        warnings.append(
            f"{path}: topic {topic!r}: {gaps} frame interval(s) longer than {_GAP_FACTOR}x the "
            f"median {median / 1e6:.3f} ms (dropped frames?)"
        )
    return times_s, 1e9 / median


def _mask(frames: np.ndarray, layout: SensorLayout | None, path: Path, topic: str) -> np.ndarray:
    if layout is not None:
        try:
            layout.check_frames(frames, f"{path}: topic {topic!r}")
        except LayoutError as exc:
            raise RecordingError(str(exc)) from None
        return np.array(layout.mask, dtype=bool)
    mask = np.any(frames != 0, axis=0)
    if not mask.any():
        mask[:] = True
    return mask


def _read_audio_chunks(
    reader: Any, conns: list[Any], store: Any, path: Path, topic: str
) -> list[tuple[int, np.ndarray, str | None]]:
    """``(receive_ns, samples, first dim label)`` per message."""
    chunks: list[tuple[int, np.ndarray, str | None]] = []
    for where, timestamp, msg in _messages(
        reader, conns, store, FLOAT32_MULTIARRAY, f"{path}: audio topic {topic!r}"
    ):
        dims = list(msg.layout.dim)
        if len(dims) > 1:
            raise RecordingError(
                f"{where}: layout.dim has {len(dims)} entries; expected mono chunks (0 or 1 entry)"
            )
        data = np.asarray(msg.data, dtype=np.float32)
        offset = int(msg.layout.data_offset)
        size = int(dims[0].size) if dims else data.size - offset
        if offset + size > data.size:
            raise RecordingError(
                f"{where}: data holds {data.size} samples; offset {offset} + size {size} needs more"
            )
        samples = data[offset : offset + size]
        if not np.all(np.isfinite(samples)):
            raise RecordingError(f"{where}: chunk holds non-finite (NaN/inf) samples")
        chunks.append((int(timestamp), samples, str(dims[0].label) if dims else None))
    if not chunks:
        raise RecordingError(f"{path}: audio topic {topic!r} has no messages")
    return chunks


def _assemble_audio(
    chunks: list[tuple[int, np.ndarray, str | None]],
    frame0_ns: int,
    path: Path,
    topic: str,
    warnings: list[str],
) -> tuple[np.ndarray, int]:
    label = chunks[0][2] or ""
    found = _RATE_LABEL.search(label)
    if found and int(found.group(1)) > 0:
        rate = int(found.group(1))
    else:
        span_ns = chunks[-1][0] - chunks[0][0]
        counted = sum(c[1].size for c in chunks[:-1])
        if len(chunks) < 2 or span_ns <= 0 or counted == 0:
            raise RecordingError(
                f"{path}: audio topic {topic!r}: no 'rate=<Hz>' label in layout.dim[0] of message 0 "
                f"and {len(chunks)} chunk(s) are too few to estimate the sample rate"
            )
        rate = int(round(counted * 1e9 / span_ns))
        warnings.append(
            f"{path}: audio topic {topic!r}: sample rate {rate} Hz estimated from the chunk timestamps"
        )
    audio = np.concatenate([c[1] for c in chunks]).astype(np.float32, copy=False)
    shift = int(round((chunks[0][0] - frame0_ns) * rate / 1e9))
    if shift > 0:
        audio = np.concatenate([np.zeros(shift, dtype=np.float32), audio])
        warnings.append(
            f"{path}: audio topic {topic!r} starts {shift / rate:.3f} s after the first frame; "
            "padded with silence"
        )
    elif shift < 0:
        audio = audio[-shift:]
        warnings.append(
            f"{path}: audio topic {topic!r} starts {-shift / rate:.3f} s before the first frame; "
            "the lead was cut"
        )
    if audio.size == 0:
        raise RecordingError(f"{path}: audio topic {topic!r} ends before the first frame")
    return np.ascontiguousarray(audio), rate


# -- writing -----------------------------------------------------------------------------------


def write_rosbag(
    path: str | os.PathLike[str],
    frames: np.ndarray,
    fps: float,
    *,
    topic: str = "/haptic_map",
    msg_type: str = IMAGE,
    start_ns: int = 0,
    audio: np.ndarray | None = None,
    sample_rate: int | None = None,
    audio_topic: str = "/audio",
    overwrite: bool = False,
    storage: str = "mcap",
) -> Path:
    """Write ``frames`` ``[T, rows, cols]`` as a rosbag2 folder at ``path``, in ``storage``
    ``"mcap"`` (the ROS 2 default since Iron) or ``"sqlite3"``.

    Message ``i`` is stamped ``start_ns + round(i * 1e9 / fps)``, both as the bag timestamp
    and, for Image, as ``header.stamp``. As Image, float frames are stored as ``32FC1``
    (float32), uint16 as ``16UC1`` and uint8 as ``8UC1``; other integer frames become ``16UC1``
    when every value fits. As Float32MultiArray every frame is float32 with a packed 2-D
    layout (``rows``, ``cols``). ``audio`` (mono float samples at ``sample_rate`` Hz) goes to
    ``audio_topic`` as Float32MultiArray chunks of ``AUDIO_CHUNK_S`` seconds labelled
    ``rate=<Hz>``, chunk ``k`` stamped at its first sample. The bag is built in a temporary
    folder that replaces ``path`` only when complete. Returns ``path``.
    """
    path = Path(path)
    if storage not in STORAGES:
        raise RecordingError(
            f"{path}: storage must be one of {'|'.join(STORAGES)}, got {storage!r}"
        )
    frames = _frames_to_write(frames, msg_type, path)
    try:
        rate = float(fps)
    except (TypeError, ValueError):
        rate = math.nan
    if isinstance(fps, bool) or not (math.isfinite(rate) and rate > 0):
        raise RecordingError(f"{path}: fps must be a positive number, got {fps!r}")
    fps = rate
    if not isinstance(start_ns, (int, np.integer)) or start_ns < 0:
        raise RecordingError(f"{path}: start_ns must be an integer >= 0, got {start_ns!r}")
    chunks = _audio_chunks(audio, sample_rate, path) if audio is not None else []
    if chunks and topic == audio_topic:
        raise RecordingError(f"{path}: audio topic and frame topic are both {topic!r}")
    if path.exists() and not overwrite:
        raise RecordingError(f"{path}: already exists (pass overwrite=True to replace it)")

    from rosbags.rosbag2 import StoragePlugin, Writer

    plugin = StoragePlugin.MCAP if storage == "mcap" else StoragePlugin.SQLITE3
    store = typestore()
    start_ns = int(start_ns)
    with atomic_dir(path) as tmp:
        # rosbags creates the bag folder itself and names the database after it, so the bag is
        # built one level down under the final name and its files are moved up.
        inner = tmp / path.name
        with Writer(inner, version=Writer.VERSION_LATEST, storage_plugin=plugin) as writer:
            conn = writer.add_connection(topic, msg_type, typestore=store)
            audio_conn = (
                writer.add_connection(audio_topic, FLOAT32_MULTIARRAY, typestore=store)
                if chunks
                else None
            )
            for i in range(frames.shape[0]):
                stamp = start_ns + round(i * 1e9 / fps)
                msg = _frame_message(store, msg_type, np.asarray(frames[i]), stamp)
                writer.write(conn, stamp, store.serialize_cdr(msg, msg_type))
            for offset, chunk in chunks:
                assert audio_conn is not None  # made whenever there are chunks
                stamp = start_ns + round(offset * 1e9 / int(sample_rate or 0))
                msg = _audio_message(store, chunk, int(sample_rate or 0))
                writer.write(audio_conn, stamp, store.serialize_cdr(msg, FLOAT32_MULTIARRAY))
        for item in inner.iterdir():
            shutil.move(str(item), str(tmp / item.name))
        inner.rmdir()
    return path


def write_rosbag_recording(recording: Recording, path: str | os.PathLike[str], **kw: Any) -> Path:
    """Write a :class:`Recording`'s frames (at its fps) and audio with :func:`write_rosbag`.

    Metadata and the layout are not stored: a bag carries the frames as a glove would publish
    them.
    """
    if recording.audio is not None:
        kw.setdefault("audio", recording.audio)
        kw.setdefault("sample_rate", recording.sample_rate)
    return write_rosbag(path, recording.frames, recording.fps, **kw)


def _frames_to_write(frames: np.ndarray, msg_type: str, path: Path) -> np.ndarray:
    if msg_type not in WRITE_TYPES:
        raise RecordingError(
            f"{path}: cannot write message type {msg_type!r}; expected {' or '.join(WRITE_TYPES)}"
        )
    frames = np.asarray(frames)
    if frames.ndim != 3 or 0 in frames.shape:
        raise RecordingError(
            f"{path}: frames must be a non-empty [T, rows, cols] array, got shape {list(frames.shape)}"
        )
    kind = frames.dtype.kind
    if kind == "f":
        out = frames.astype(np.float32, copy=False)
    elif kind in "ui" and frames.dtype not in (np.uint8, np.uint16):
        lo, hi = int(frames.min()), int(frames.max())
        if lo < 0 or hi > np.iinfo(np.uint16).max:
            raise RecordingError(
                f"{path}: integer frames must lie in [0, 65535] to be stored as 16UC1, got [{lo}, {hi}]"
            )
        out = frames.astype(np.uint16)
    elif kind == "u":
        out = frames
    else:
        raise RecordingError(f"{path}: frames must be numbers, got dtype {frames.dtype}")
    if msg_type == FLOAT32_MULTIARRAY:
        out = out.astype(np.float32, copy=False)
    return out


def _audio_chunks(
    audio: np.ndarray, sample_rate: int | None, path: Path
) -> list[tuple[int, np.ndarray]]:
    """``(first sample index, samples)`` chunks of the audio track."""
    x = np.asarray(audio)
    if x.ndim != 1 or x.size == 0:
        raise RecordingError(f"{path}: audio must be non-empty mono (1-D), got shape {x.shape}")
    if x.dtype.kind != "f":
        raise RecordingError(f"{path}: audio must be float samples, got dtype {x.dtype}")
    if not np.all(np.isfinite(x)):
        raise RecordingError(f"{path}: audio holds non-finite (NaN/inf) samples")
    if (
        sample_rate is None
        or isinstance(sample_rate, bool)
        or not isinstance(sample_rate, (int, np.integer))
        or sample_rate <= 0
    ):
        raise RecordingError(
            f"{path}: audio needs a positive integer sample_rate, got {sample_rate!r}"
        )
    x = x.astype(np.float32, copy=False)
    size = max(1, round(AUDIO_CHUNK_S * int(sample_rate)))
    return [(k, x[k : k + size]) for k in range(0, x.size, size)]


def _stamp(store: Any, stamp_ns: int) -> Any:
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return store.types["builtin_interfaces/msg/Time"](sec=sec, nanosec=nanosec)


def _frame_message(store: Any, msg_type: str, frame: np.ndarray, stamp_ns: int) -> Any:
    rows, cols = frame.shape
    if msg_type == IMAGE:
        cells = frame.astype(frame.dtype.newbyteorder("<"), copy=False)
        header = store.types["std_msgs/msg/Header"](stamp=_stamp(store, stamp_ns), frame_id="")
        return store.types[IMAGE](
            header=header,
            height=rows,
            width=cols,
            encoding=_WRITE_ENCODINGS[frame.dtype],
            is_bigendian=0,
            step=cols * frame.dtype.itemsize,
            data=np.frombuffer(np.ascontiguousarray(cells).tobytes(), dtype=np.uint8),
        )
    dim = store.types["std_msgs/msg/MultiArrayDimension"]
    layout = store.types["std_msgs/msg/MultiArrayLayout"](
        dim=[
            dim(label="rows", size=rows, stride=rows * cols),
            dim(label="cols", size=cols, stride=cols),
        ],
        data_offset=0,
    )
    return store.types[FLOAT32_MULTIARRAY](
        layout=layout, data=np.ascontiguousarray(frame, dtype=np.float32).ravel()
    )


def _audio_message(store: Any, chunk: np.ndarray, sample_rate: int) -> Any:
    dim = store.types["std_msgs/msg/MultiArrayDimension"]
    layout = store.types["std_msgs/msg/MultiArrayLayout"](
        dim=[dim(label=f"rate={sample_rate}", size=chunk.size, stride=chunk.size)], data_offset=0
    )
    return store.types[FLOAT32_MULTIARRAY](layout=layout, data=np.ascontiguousarray(chunk))
