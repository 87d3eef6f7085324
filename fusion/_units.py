"""Angle unit factors shared by the fusion modules (one name each, named for what they convert)."""
import math

DEG_PER_RAD = 180.0 / math.pi
"""Multiply radians (or rad/s) by this to get degrees (deg/s)."""
RAD_PER_DEG = math.pi / 180.0
"""Multiply degrees (or deg/s) by this to get radians (rad/s)."""
