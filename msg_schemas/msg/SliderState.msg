# State of the slider on the belt at one instant of simulated time.
# Dimensionless quantities follow the paper: time tau = omega*t, position z = x/h,
# forces in units of k*h. Physical quantities are in SI units.

uint8 PHASE_SLIP=0         # z_dot < V: the belt drags the slider forward with mu*R
uint8 PHASE_STICK=1        # z_dot = V exactly: the slider rides the belt
uint8 PHASE_OVERSHOOT=2    # z_dot > V: the slider outruns the belt, friction reversed
uint8 PHASE_DETACHED=3     # R <= 0: contact lost, no friction

std_msgs/Header header     # stamp: simulated time t = tau/omega [s] on the /clock time line; frame_id: "belt"
uint32 segment             # recording segment, incremented by every reset of the simulation
float64 tau                # dimensionless time tau = omega*t [-]
float64 z                  # dimensionless position x/h, positive in the belt's direction [-]
float64 z_dot              # dimensionless velocity dz/dtau [-]
float64 x                  # position [m]
float64 x_dot              # velocity [m/s]
float64 contact_force      # normal contact force R, dimensionless (units of k*h) [-]
float64 friction_force     # tangential friction force on the slider, positive in the belt's direction, dimensionless [-]
float64 friction_coefficient  # friction coefficient mu in effect (mu_s while stuck, 0 when detached) [-]
float64 belt_speed         # dimensionless belt speed V in effect [-]
float64 normal_load        # dimensionless normal load n in effect [-]
uint8 phase                # one of the PHASE_* constants
bool stick                 # true while phase == PHASE_STICK
