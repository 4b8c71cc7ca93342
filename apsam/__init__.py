"""APSAM: the argument-principle stability assessment of grey-box DFIG systems.

The numerical modules work on data alone (they never import :mod:`emt` or :mod:`sweep`): a
user with measured admittance data needs no simulator.
"""

from .errors import InputError
from .grid import MeasuredGrid, SeriesRLC
from .io import read_response, write_response
from .response import FrequencyResponse

__all__ = [
    "FrequencyResponse",
    "InputError",
    "MeasuredGrid",
    "SeriesRLC",
    "read_response",
    "write_response",
]
__version__ = "0.1.0"
