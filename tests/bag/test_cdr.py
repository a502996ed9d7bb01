"""The analysis's own CDR decoding against rclpy's serialisation (the reference)."""

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64MultiArray, MultiArrayDimension, String

from bldc_sim_pkg.bag import BagError, cdr


@pytest.mark.parametrize('rows', [0, 1, 7])
def test_a_telemetry_batch_decodes_as_rclpy_wrote_it(rows):
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label='samples', size=rows, stride=rows * 3),
                      MultiArrayDimension(label='t,ia,torque', size=3, stride=3)]
    msg.layout.data_offset = 0
    values = np.arange(rows * 3, dtype=float) * 0.25 - 1.0
    msg.data = values.tolist()
    decoded = cdr.float64_multiarray(serialize_message(msg))
    assert [(d.label, d.size, d.stride) for d in decoded.dims] == [
        ('samples', rows, rows * 3), ('t,ia,torque', 3, 3)]
    assert np.array_equal(decoded.data, values)


def test_strings_and_bad_bytes():
    assert cdr.string(serialize_message(String(data='motor: {ke: 0.1}'))) == 'motor: {ke: 0.1}'
    with pytest.raises(BagError, match='not a CDR message'):
        cdr.string(b'\x07\x07')
    good = serialize_message(String(data='abcdef'))
    with pytest.raises(BagError, match='cut short'):
        cdr.string(good[:8])
