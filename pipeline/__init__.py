"""The application layer: one recording end to end, batches, Rerun overlays, reports and the
`ppclmp` command line. Uses `ingest`, `fusion` and `model`; nothing imports it."""
