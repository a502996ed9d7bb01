"""rosbag2-compatible MCAP bags: writing, reading, checking and repairing, without rclpy.

A bag is a directory holding `metadata.yaml` (rosbag2 version 9, storage `mcap`) and
`<name>_0.mcap`, `<name>_1.mcap`, ... (profile `ros2`, schemas `ros2msg` with complete nested
definitions, messages `cdr`). A bare `.mcap` file is accepted wherever a bag is read.
"""

from bldc_commutator_pkg.interface.msgdef import message_definition, type_hash

from .errors import BagError
from .qos import default_qos, qos_from_yaml, qos_to_yaml
from .reader import BagInfo, BagMessage, check_bag, open_bag
from .reindex import reindex_bag
from .writer import BagWriter

__all__ = [
    'BagError', 'BagInfo', 'BagMessage', 'BagWriter', 'check_bag', 'default_qos',
    'message_definition', 'open_bag', 'qos_from_yaml', 'qos_to_yaml', 'reindex_bag',
    'type_hash',
]
