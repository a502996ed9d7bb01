"""The physics library: motor, six-switch bridge with diodes, Hall sensors (no ROS imports)."""

from .bridge import ShootThroughError
from .options import OPTION_SPECS_BY_NAME, PlantOptions
from .params import PARAM_SPECS, ParameterError, PlantParams, load_params
from .plant import (
    EDGE_COLUMNS,
    SAMPLE_COLUMNS,
    Measurement,
    OverspeedError,
    Plant,
    PlantError,
)

__all__ = [
    'EDGE_COLUMNS', 'OPTION_SPECS_BY_NAME', 'PARAM_SPECS', 'SAMPLE_COLUMNS', 'Measurement',
    'OverspeedError', 'ParameterError', 'Plant', 'PlantError', 'PlantOptions', 'PlantParams',
    'ShootThroughError', 'load_params',
]
