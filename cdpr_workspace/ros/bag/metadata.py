"""A bag's metadata as rosbag2 writes it: metadata.yaml (version 9, Jazzy),
its topics with their QoS profiles and type hashes."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import yaml

BAG_VERSION = 9


def duration(ns: int) -> dict:
    return {"sec": int(ns // 1_000_000_000), "nsec": int(ns % 1_000_000_000)}


def qos_dict(profile) -> dict:
    """rosbag2's QoS dictionary of an rclpy QoSProfile."""
    def name(policy) -> str:
        return policy.name.lower()

    return {
        "history": name(profile.history),
        "depth": int(profile.depth),
        "reliability": name(profile.reliability),
        "durability": name(profile.durability),
        "deadline": duration(profile.deadline.nanoseconds),
        "lifespan": duration(profile.lifespan.nanoseconds),
        "liveliness": name(profile.liveliness),
        "liveliness_lease_duration": duration(profile.liveliness_lease_duration.nanoseconds),
        "avoid_ros_namespace_conventions": bool(profile.avoid_ros_namespace_conventions),
    }


@dataclass
class Topic:
    """A topic of a bag: its channel and the messages written to it."""

    name: str
    type: str
    qos: list[dict]
    hash: str
    channel: int
    count: int = 0


def bag_metadata(topics: dict, on_disk: dict, first: int | None, last: int | None, file_name: str) -> dict:
    """metadata.yaml's content for the ``topics`` ((name, type) -> Topic) of
    which ``on_disk`` messages are in chunks on disk, logged from ``first`` to
    ``last`` [ns since the epoch], in the MCAP file ``file_name``."""
    start = first or 0
    duration = (last or 0) - start
    on_disk = {key: on_disk.get(key, 0) for key in topics}
    count = sum(on_disk.values())
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.name,
                    "type": t.type,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": t.qos,
                    "type_description_hash": t.hash,
                },
                "message_count": on_disk[key],
            }
            for key, t in topics.items()
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": count,
            }
        ],
        "custom_data": None,
        "ros_distro": "jazzy",
    }


def write_metadata(directory: Path, info: dict) -> None:
    """metadata.yaml of the bag in ``directory``, replaced atomically."""
    text = yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)
    tmp = directory / ".metadata.yaml.tmp"
    tmp.write_text(text)
    os.replace(tmp, directory / "metadata.yaml")
