"""MCAP IMU logs: the names of the former single module, re-exported from the modules that now
hold them: `mcap_records` (record walk), `mcap_decode` (IMU channel decoding), `mcap_read`
(scan, stream and read) and `mcap_write` (writer). New code imports from `ingest` or those modules."""
from .mcap_decode import _cdr_imu_fast, _ImuDecoder, classify_channel, imu_channel_problem  # noqa: F401
from .mcap_read import ChannelSummary, McapScan, iter_decoded, iter_imu_messages, read_mcap, scan_mcap  # noqa: F401
from .mcap_records import (MAGIC, RECORD_SIZE_LIMIT, ChannelRec, SchemaRec, ScanState, iter_records,  # noqa: F401
                           mcap_files, open_state)
from .mcap_write import DEFAULT_START_NS, _cdr_imu_encode, write_imu_mcap  # noqa: F401
from .imu_schema import SENSORS_METADATA_NAME  # noqa: F401
