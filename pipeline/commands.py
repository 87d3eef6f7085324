"""The sub-commands of `ppclmp`, in `ppclmp --help` order, with their one-line help.

Each lives in `pipeline/cmd_<name>.py` with ``add_parser(subparsers)``; the CLI imports only the
module of the command being run (so `ppclmp --help` imports no model, numba or scipy). A new
command: one line here and its module. Help text is argparse format text: write a literal % as %%.
"""

COMMANDS: dict[str, str] = {
    "simulate": "predict one gait cycle from toe-off initial conditions",
    "run": "one recording end to end: events, initial conditions, predicted cycle",
    "batch": "many patients' recordings: a report per patient and a cohort index (local pool or Dask cluster)",
    "inspect": "show what a recording holds (sensors, sides, rates, units, axes, problems)",
    "convert": "convert a CSV/table IMU recording into a ROS 2 IMU MCAP (with metadata)",
    "events": "detect heel strikes, toe-offs and strides in a recording",
    "sweep": "simulate every combination of initial conditions and subjects (Table 1) to Parquet",
    "sensitivity": "Table 3: output statistics and %% variation explained per input, from a sweep",
    "optimize": "initial conditions minimising the global error E (Eq. 17) for one subject",
    "periodic": "a periodic gait (fixed point of the stride map) for one subject, with its Floquet multipliers",
    "warmup": "compile the model once (for an install or an image build), so the first real command starts fast",
}
