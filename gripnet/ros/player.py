"""``gripnet ros-play``: publish a recording (or a bag) as glove frames, so a demo needs no glove.

Frames from ``--start`` seconds of the recording on are published at ``rate`` times real time,
each with ``header.stamp`` set to the moment it is sent, as a glove driver would. The player
prints one JSON line first, ``{"t0": ..., "start_s": ..., "rate": ..., "fps": ...}``: a frame
stamped ``s`` is recording time ``start_s + (s - t0) * rate``. ``--stop-after S`` stops at S
seconds of the recording (to show the node holding on a stale stream).
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np


def _frames(path: Path) -> tuple[np.ndarray, float]:
    if (path / "metadata.yaml").is_file():
        from gripnet.io.rosbag import read_rosbag

        movie = read_rosbag(path)
        return movie.frames, movie.fps
    from gripnet.recording import load_recording

    rec = load_recording(path, mmap=True, audio=False)
    return rec.frames, rec.fps


def play(
    path: Path,
    *,
    topic: str = "/gripnet/haptic_map",
    rate: float = 1.0,
    msg_type: str = "image",
    start_s: float = 0.0,
    stop_after_s: float | None = None,
    wait_for_subscriber_s: float = 10.0,
) -> int:
    """Publish and return the number of frames sent."""
    from gripnet.ros import import_rospy

    rospy = import_rospy()
    from sensor_msgs.msg import Image
    from std_msgs.msg import Float32MultiArray, MultiArrayDimension

    frames, fps = _frames(path)
    rospy.init_node("gripnet_player", anonymous=True, disable_signals=True)
    cls = Image if msg_type == "image" else Float32MultiArray
    pub = rospy.Publisher(topic, cls, queue_size=100)
    deadline = time.monotonic() + wait_for_subscriber_s
    while pub.get_num_connections() == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    first = int(round(start_s * fps))
    stop = len(frames) if stop_after_s is None else min(len(frames), int(round(stop_after_s * fps)))
    t0 = time.monotonic()
    ros_t0 = rospy.get_time()
    print(json.dumps({"t0": ros_t0, "start_s": first / fps, "rate": rate, "fps": fps}), flush=True)
    sent = 0
    for i in range(first, stop):
        delay = t0 + (i - first) / (fps * rate) - time.monotonic()
        if delay > 0:
            time.sleep(delay)
        frame = np.asarray(frames[i])
        if cls is Image:
            f = frame.astype(np.float32) if frame.dtype != np.uint16 else frame
            msg = Image(
                height=f.shape[0],
                width=f.shape[1],
                encoding="32FC1" if f.dtype == np.float32 else "16UC1",
                is_bigendian=0,
                step=f.shape[1] * f.itemsize,
                data=f.tobytes(),
            )
            msg.header.stamp = rospy.Time.from_sec(ros_t0 + (i - first) / (fps * rate))
        else:
            msg = Float32MultiArray(data=frame.astype(np.float32).ravel().tolist())
            msg.layout.dim = [
                MultiArrayDimension(label="rows", size=frame.shape[0], stride=frame.size),
                MultiArrayDimension(label="cols", size=frame.shape[1], stride=frame.shape[1]),
            ]
        pub.publish(msg)
        sent += 1
        if rospy.is_shutdown():
            break
    return sent
