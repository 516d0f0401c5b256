"""Bags in the rosbag2 layout, MCAP storage: what ``ros2 bag record`` writes.

A bag is a directory ``<bag>/`` with ``metadata.yaml`` (rosbag2 version 9, Jazzy)
and ``<bag>_0.mcap``: MCAP profile ``ros2``, one ``ros2msg`` schema per type (the
.msg text followed by its dependencies), channels with encoding ``cdr`` and the
metadata ``offered_qos_profiles`` and ``topic_type_hash``, and a ``rosbag2``
metadata record holding the same YAML as metadata.yaml.  Serialisation of
messages is the caller's (bytes in); this module does file I/O only.

Crash safety and indexes: the MCAP file is chunked and indexed as rosbag2's
default MCAP profile writes it (chunk and message indexes, statistics and the
summary at close), so Foxglove's and Lichtblick's indexed reader opens it and
seeks.  A chunk is closed at least every CHUNK_PERIOD seconds (by a thread of
the writer when messages wait, and at each new topic) and goes to the file in
one ``pwrite`` together with an empty-summary footer that the next write
overwrites, so the file on disk is a complete streamable MCAP after every
chunk: a killed process (SIGKILL included) loses at most the last
CHUNK_PERIOD of messages, and ``bag recover`` then rebuilds the summary and
the indexes.  ``fsync`` runs at most every FSYNC_PERIOD seconds and at close.
``metadata.yaml`` is written at open, at each new topic, after each chunk (it
counts the messages on disk) and at close.  A write that fails (disk full) is
rolled back to the last complete chunk and raises :class:`BagError`; what was
written stays readable.  ``recover`` (recovery.py) rebuilds a finished bag from
any leftover file.

The package is split as rosbags splits its writer: ``storage`` (the MCAP file),
``metadata`` (metadata.yaml, topics, QoS), ``definitions`` (schemas and type
hashes), ``recovery`` (``bag recover``).
"""

from .errors import BagError
from .metadata import BAG_VERSION, qos_dict
from .recovery import Recovery, recover
from .storage import CHUNK_BYTES, CHUNK_PERIOD, METADATA_PERIOD, MCAP_MAGIC, BagWriter, new_bag_directory

__all__ = ["BAG_VERSION", "CHUNK_BYTES", "CHUNK_PERIOD", "METADATA_PERIOD", "MCAP_MAGIC", "BagError", "BagWriter",
           "Recovery", "new_bag_directory", "qos_dict", "recover"]
