# The six gate duties of the bridge, on `gates`. From the commutator: its reply to the plant's
# stop `seq` (reply true), with the sim time it wants to be asked again at the latest and
# either its predicted replies or a delegated current loop. From any other publisher: plain
# duties (reply false), applied on arrival by a real-time plant and ignored by a lock-step one.
# Switches: Q1 A+, Q2 C-, Q3 B+, Q4 A-, Q5 C+, Q6 B- (Q1, Q3, Q5 high side).

int64 NO_WAKE = -1         # wake_ns: no wake time; ask again at the next Hall edge only

std_msgs/Header header     # stamp: sim time of the stop answered (a reply) or of the command
float64[6] duties          # [1] Q1..Q6, each in [0, 1]
bool reply                 # true: the reply to stop seq; false: plain duties
uint64 seq                 # the stop answered
int64 wake_ns              # [ns] sim time to be asked again at the latest, or NO_WAKE
GatePrediction[<=64] predictions  # the replies at wake_ns, then at each next wake, if no Hall edge comes first
Delegation[<=1] delegation        # the current loop handed to the plant's copy until the next Hall edge
