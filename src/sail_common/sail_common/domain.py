"""A ROS domain id of this process's own, so concurrent runs on one machine never hear each other.

``claim_domain()`` takes a free id of 5, 10, ..., 225 (0 is the default that stray nodes use),
holding an exclusive lock file for it in the temp folder for as long as the process lives; a
crashed process releases its lock with it. An id set explicitly in ``ROS_DOMAIN_ID`` is kept.
Discovery is kept on localhost. Pure Python: importable before rclpy reads the environment.

The ids are five apart because DDS tells domains apart by port: domain d's participant number p
listens on 7400 + 250 d + 10 + 2 p (the RTPS well-known ports), so a process with more than ~120
participants on one domain at once reaches into the next domain's ports, where the two domains'
participants may find each other. Five apart, that takes ~620.
"""

from __future__ import annotations

import fcntl
import os
from pathlib import Path
import tempfile

LOCK_DIR = Path(tempfile.gettempdir()) / "sail_ros_domains"
DOMAIN_RANGE = range(5, 230, 5)  # valid for every RMW (ids up to 232), each 1,250 ports from the next
_held: dict[int, object] = {}


def claim_domain(respect_environment: bool = True) -> int:
    """Set ``ROS_DOMAIN_ID`` to a free id (or keep an explicit one) and ``ROS_AUTOMATIC_DISCOVERY_RANGE``."""
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ.pop("ROS_STATIC_PEERS", None)
    explicit = os.environ.get("ROS_DOMAIN_ID", "").strip()
    if respect_environment and explicit:
        return int(explicit)
    if _held:
        return next(iter(_held))
    LOCK_DIR.mkdir(exist_ok=True)
    start = os.getpid() % len(DOMAIN_RANGE)
    for k in range(len(DOMAIN_RANGE)):
        domain = DOMAIN_RANGE[(start + k) % len(DOMAIN_RANGE)]
        handle = open(LOCK_DIR / f"{domain}.lock", "w")  # held for the process's life
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        _held[domain] = handle
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        return domain
    raise RuntimeError(f"no free ROS domain id in {DOMAIN_RANGE.start}..{DOMAIN_RANGE.stop - 1} on this machine")
