"""The one exception type `ingest/` raises for bad input."""


class IngestError(ValueError):
    """A file or channel cannot be read as asked.

    The message names the file (and the channel/topic where there is one), says what was wrong
    and what was expected, e.g. ``"walk.mcap: channel /imu/left: schema 'foo/Bar' is not an IMU
    schema (expected sensor_msgs/msg/Imu, ppclmp.Imu JSON or protobuf)"``.
    """
