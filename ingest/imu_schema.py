"""The IMU message schemas the project reads and writes, in the three MCAP encodings.

* ROS 2: ``sensor_msgs/msg/Imu`` (``ros2msg`` schema, ``cdr`` messages). ROS units: rad/s, m/s².
* JSON: ``ppclmp.Imu`` (``jsonschema`` schema = `IMU_JSON_SCHEMA`, published as
  ``ingest/schemas/imu.schema.json``; ``json`` messages). Units default to rad/s and m/s² and may
  be given per message (``gyro_units``, ``acc_units``) or per channel (channel metadata).
* Protobuf: ``ppclmp.Imu`` (`imu_proto_class`; ``protobuf`` schema and messages), same fields.

Any JSON or protobuf schema whose messages carry ``angular_velocity`` and ``linear_acceleration``
objects with ``x``, ``y``, ``z`` is recognised as IMU (found by schema, not by topic).
"""
from __future__ import annotations

import functools

ROS2_IMU_NAMES = ("sensor_msgs/msg/Imu", "sensor_msgs/Imu")

ROS2_IMU_MSGDEF = """\
std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""

JSON_SCHEMA_NAME = "ppclmp.Imu"
_VEC = {
    "type": "object",
    "properties": {"x": {"type": "number"}, "y": {"type": "number"}, "z": {"type": "number"}},
    "required": ["x", "y", "z"],
}
IMU_JSON_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "$id": "https://ppclmp.invalid/schemas/imu.schema.json",
    "title": "ppclmp.Imu",
    "description": (
        "One IMU sample. Sensor frame. Units: angular_velocity in gyro_units (default rad/s), "
        "linear_acceleration (specific force, includes gravity) in acc_units (default m/s2)."
    ),
    "type": "object",
    "properties": {
        "timestamp": {
            "type": "object",
            "description": "sensor time stamp (like a ROS header stamp); optional, else the MCAP log time is used",
            "properties": {"sec": {"type": "integer"}, "nsec": {"type": "integer", "minimum": 0, "maximum": 999999999}},
            "required": ["sec", "nsec"],
        },
        "frame_id": {"type": "string", "description": "sensor name, e.g. left_shank; used with the topic to find side and segment"},
        "angular_velocity": _VEC,
        "linear_acceleration": _VEC,
        "gyro_units": {"enum": ["rad/s", "deg/s"], "default": "rad/s"},
        "acc_units": {"enum": ["m/s2", "g"], "default": "m/s2"},
    },
    "required": ["angular_velocity", "linear_acceleration"],
}

PROTO_PACKAGE = "ppclmp"
PROTO_NAME = "ppclmp.Imu"


@functools.lru_cache(maxsize=1)
def imu_proto_class():
    """The protobuf message class ``ppclmp.Imu`` (built at run time; no protoc needed).

    Fields: ``int64 timestamp_ns = 1; string frame_id = 2; Vector3 angular_velocity = 3;
    Vector3 linear_acceleration = 4; string gyro_units = 5; string acc_units = 6`` with
    ``message Vector3 { double x = 1; double y = 2; double z = 3; }``."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    F = descriptor_pb2.FieldDescriptorProto
    fdp = descriptor_pb2.FileDescriptorProto(name="ppclmp/imu.proto", package=PROTO_PACKAGE, syntax="proto3")
    vec = fdp.message_type.add(name="Vector3")
    for i, n in enumerate("xyz", 1):
        vec.field.add(name=n, number=i, type=F.TYPE_DOUBLE, label=F.LABEL_OPTIONAL)
    imu = fdp.message_type.add(name="Imu")
    imu.field.add(name="timestamp_ns", number=1, type=F.TYPE_INT64, label=F.LABEL_OPTIONAL)
    imu.field.add(name="frame_id", number=2, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    imu.field.add(name="angular_velocity", number=3, type=F.TYPE_MESSAGE, type_name=".ppclmp.Vector3", label=F.LABEL_OPTIONAL)
    imu.field.add(name="linear_acceleration", number=4, type=F.TYPE_MESSAGE, type_name=".ppclmp.Vector3", label=F.LABEL_OPTIONAL)
    imu.field.add(name="gyro_units", number=5, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    imu.field.add(name="acc_units", number=6, type=F.TYPE_STRING, label=F.LABEL_OPTIONAL)
    pool = descriptor_pool.DescriptorPool()
    pool.Add(fdp)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(PROTO_NAME))


SCALAR_JSON_SCHEMA_NAME = "ppclmp.Scalar"
SCALAR_TOPIC_PREFIX = "/ppclmp/channels/"
SCALAR_JSON_SCHEMA = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "ppclmp.Scalar",
    "description": "One sample of an auxiliary channel (e.g. a foot-pressure insole); becomes Recording.channels[name]",
    "type": "object",
    "properties": {
        "timestamp": IMU_JSON_SCHEMA["properties"]["timestamp"],
        "value": {"type": "number"},
        "units": {"type": "string"},
    },
    "required": ["value"],
}

SENSORS_METADATA_NAME = "ppclmp.sensors"
"""MCAP metadata record in which the writer declares each sensor's side, segment and axes."""
