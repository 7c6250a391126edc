"""ROS 1 glue: the release controller as a ROS node, and a player of recordings.

ROS 1 comes from Debian's packages (``ros-core``, ``python3-rospy``, ``python3-std-msgs``,
``python3-sensor-msgs``, ``python3-std-srvs`` for the node's ``~rearm`` service), installed for the system Python under
``/usr/lib/python3/dist-packages``. :func:`import_rospy` is the one place that makes them
importable beside gripnet's own environment: it *appends* that folder to ``sys.path`` (so
the environment's numpy, torch, ... still win) and only when a ROS command runs -- nothing
in the core package imports ROS. ``GRIPNET_ROS_PYTHONPATH`` points elsewhere (a ROS built
from source, another distribution).

ROS 2 would take the same topics and messages through ``rclpy`` (``sensor_msgs/msg/Image``,
``std_msgs/msg/Float32MultiArray``, ``std_msgs/msg/Bool``, ``std_msgs/msg/String``); the
node's logic lives in :class:`gripnet.ros.node.ReleaseNode` apart from the ROS calls, so a
ROS 2 node is that class plus an rclpy subscription, timer and two publishers. Bags already
work with ROS 2 through ``rosbags`` (``gripnet control --source replay:BAG``).
"""

from __future__ import annotations

import os
import sys
from types import ModuleType

from gripnet.errors import GripnetError

ROS_DIST_PACKAGES = "/usr/lib/python3/dist-packages"


def import_rospy() -> ModuleType:
    """``rospy``, from the environment or from Debian's ROS packages."""
    try:
        import rospy

        return rospy
    except ImportError:
        pass
    extra = os.environ.get("GRIPNET_ROS_PYTHONPATH", ROS_DIST_PACKAGES)
    for p in extra.split(os.pathsep):
        if p and p not in sys.path:
            sys.path.append(p)
    try:
        import rospy
    except ImportError as exc:
        raise GripnetError(
            f"ROS 1 (rospy) is not installed ({exc}); on Debian: apt install ros-core "
            "python3-rospy python3-std-msgs python3-sensor-msgs python3-std-srvs"
        ) from None
    return rospy
