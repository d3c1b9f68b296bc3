"""Reference signals y_r(t) for the controller: sine, step, square, ramp and table, and a
smoothing second-order prefilter (equations: ``reference/README.md``).

Pure Python floats; never imports any FMI code. Imports inside this package are relative so
that the reference FMU can ship it under a unique package name.
"""

from .csvtable import TableError, read_table_csv
from .prefilter import DEFAULT_MAX_SUBSTEP, Prefilter, ReferenceGenerator
from .signals import SIGNALS, Ramp, Sine, Square, Step, Table, make_signal

__all__ = [
    "SIGNALS",
    "Sine",
    "Step",
    "Square",
    "Ramp",
    "Table",
    "make_signal",
    "TableError",
    "read_table_csv",
    "DEFAULT_MAX_SUBSTEP",
    "Prefilter",
    "ReferenceGenerator",
]
