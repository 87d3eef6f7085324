"""Options every command spells the same way (issue 12 item 9).

* ``-o/--output FILE``: write what the command prints (text, or JSON with ``--json``) to FILE
  instead of standard output (``-`` = standard output), atomically.
* ``--force``: replace an existing output that does not look like a ppclmp output.
* ``--sex``, ``--stature-m``, ``--mass-kg``: the subject (``--stature`` and ``--mass`` are kept as
  aliases of the last two).
"""
from __future__ import annotations


def add_output_options(p, what: str = "the text (or --json) output") -> None:
    p.add_argument("-o", "--output", metavar="FILE", help=f"write {what} to FILE instead of standard output (atomically)")
    p.add_argument("--force", action="store_true", help="replace existing output files even when they do not look like ppclmp outputs")


def add_subject_options(p, *, required: bool = False, defaults: dict | None = None, what: str = "") -> None:
    d = defaults or {}

    def h(text, key):
        return text + (f" (default {d[key]})" if key in d else "") + what

    p.add_argument("--sex", choices=["male", "female"], required=required and "sex" not in d, default=d.get("sex"), help=h("the walker's sex", "sex"))
    p.add_argument("--stature-m", "--stature", dest="stature_m", type=float, metavar="M", required=required and "stature_m" not in d,
                   default=d.get("stature_m"), help=h("stature in metres", "stature_m"))
    p.add_argument("--mass-kg", "--mass", dest="mass_kg", type=float, metavar="KG", required=required and "mass_kg" not in d,
                   default=d.get("mass_kg"), help=h("body mass in kg", "mass_kg"))


def generator() -> str:
    """``"ppclmp <version>"``: the mark JSON outputs carry (see `pipeline.atomic.looks_ours`)."""
    from .cli import _version

    return f"ppclmp {_version()}"
