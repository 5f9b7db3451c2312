"""frictional-fingers: frictional fingering of air displacing a granular suspension
in a Hele-Shaw cell, after Eriksen et al., Phys. Rev. E 92, 032203 (2015)."""

__version__ = "0.5.0"

from .config import Config, ConfigError
from .simulation import Result, Simulation, simulate
from .storage import RunFileError, open_run

__all__ = [
    "Config",
    "ConfigError",
    "Result",
    "RunFileError",
    "Simulation",
    "__version__",
    "open_run",
    "simulate",
]
