# A Hall fault as the commutator recorded it.

uint8 INVALID_CODE = 0       # 000/111 (3 Halls) or not one of the 12 codes (6 Halls)
uint8 SECTOR_JUMP = 1        # a valid code more than one sector from the last one
uint8 WIRING = 2             # the sequence contradicts the command: miswired Halls (latched)
uint8 SENSOR_FAILED = 3      # 6 Halls: one sensor stuck; running on the other five

uint8 kind
float64 t                    # [s] time of the update that saw it
uint8 code                   # the Hall code handed in
string message               # what was seen and what the commutator does about it
int8 sensor                  # 0..5 = HA HB HC HA' HB' HC' when one sensor is to blame, else -1
