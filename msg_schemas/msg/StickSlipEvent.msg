# A discrete event of the nonsmooth dynamics, located exactly in time, or a command applied.
# Dimensionless quantities follow the paper (tau = omega*t, z = x/h, forces in units of k*h).

uint8 KIND_STICK_ONSET=0        # z_dot reached V and static friction holds the slider
uint8 KIND_STICK_TO_SLIP=1      # the holding force reached mu_s*R pulling back: slip starts
uint8 KIND_OVERSHOOT_START=2    # the slider starts to move faster than the belt
uint8 KIND_OVERSHOOT_END=3      # z_dot came back to V from above
uint8 KIND_DETACHMENT=4         # R reached 0: contact lost
uint8 KIND_CONTACT_REGAINED=5   # R became positive again: contact regained
uint8 KIND_COMMAND_APPLIED=6    # a belt-speed or normal-load command took effect (see command, value)
uint8 KIND_RESET=7              # the simulation was reset to its initial state; a new segment starts
uint8 KIND_STATUS=8             # numerical trouble (e.g. event storm); see command for the message
uint8 KIND_COMMAND_REJECTED=9   # a command the node refused (NaN, out of range): value as sent, command "<name>: <reason>"
uint8 KIND_PARAMETERS_CHANGED=10  # a model parameter changed (SetParameters or a scenario): command = its name, value = new value

std_msgs/Header header     # stamp: simulated time of the event t = tau/omega [s]
uint32 segment             # recording segment the event belongs to
uint8 kind                 # one of the KIND_* constants
float64 tau                # exact dimensionless event time [-]
float64 z                  # dimensionless position at the event [-]
float64 z_dot              # dimensionless velocity at the event [-]
float64 contact_force      # normal contact force R at the event, dimensionless [-]
uint8 phase_before         # SliderState PHASE_* constant before the event
uint8 phase_after          # SliderState PHASE_* constant after the event
float64 belt_speed         # dimensionless belt speed V in effect after the event [-]
float64 normal_load        # dimensionless normal load n in effect after the event [-]
string command             # KIND_COMMAND_APPLIED: "belt_speed" or "normal_load"; KIND_PARAMETERS_CHANGED: the parameter;
                           # KIND_COMMAND_REJECTED: "<name>: <reason>"; KIND_STATUS: a message; else empty
float64 value              # KIND_COMMAND_APPLIED/_REJECTED: the commanded value; KIND_PARAMETERS_CHANGED: the new value; else 0
