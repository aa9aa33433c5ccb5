"""The ground station's MAVLink link (MAVLink 2, dialect common).

- :mod:`gcs.link.transport` — ``MavutilTransport(url)``: bytes in/out over any pymavlink URL.
- :mod:`gcs.link.frames` — CRC-checked frame scanning/encoding for the 50 Hz hot path.
- :mod:`gcs.link.connection` — ``GcsLink(transport, clock, sysid=245, compid=190, tlog=None)``:
  parser, own HEARTBEAT at 1 Hz, TIMESYNC delay, loss from sequence gaps, message rates.
- :mod:`gcs.link.state` — ``VehicleState`` (every field with its receive time, ``age(group, now)``),
  PX4 ``custom_mode`` decoding.
- :mod:`gcs.link.commands` — non-blocking COMMAND_LONG sender with ACK matching, timeout, retries.
- :mod:`gcs.link.tlog` — ``TlogWriter`` (both directions, flushed per record) and ``read_tlog``.
- :mod:`gcs.link.sidechannel` — non-blocking client of the bundled sim's JSON side channel.
"""
