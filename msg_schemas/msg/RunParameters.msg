# The run parameters of one bistable_sim node: its whole parameter set at one instant.
# Published on a latched topic (transient local, depth 1, reliable) at start and on every
# change, so any recorder of the node's topics holds them. Dimensionless quantities follow
# the paper (tau = omega*t, z = x/h); physical ones are in SI units.

std_msgs/Header header     # stamp: simulated time [s] from which these values hold; frame_id: "belt"
string version             # bistable_sim version of the node
uint32 segment             # recording segment these values belong to
float64 zeta               # damping ratio c/(m*omega) [-]
float64 alpha              # spring pre-compression ratio a0/h [-]
float64 normal_load        # dimensionless normal load n [-]
float64 belt_speed         # dimensionless belt speed V [-]
float64 mu_s               # static friction coefficient [-]
float64 mu_k               # kinetic friction coefficient [-]
float64 d                  # Stribeck decay rate [-]
float64 omega              # natural frequency sqrt(k/m) [rad/s]
float64 h                  # pivot height [m]
float64 sample_rate        # SliderState samples per simulated second [Hz]
float64 z0                 # initial dimensionless position (restored by reset) [-]
float64 z_dot0             # initial dimensionless velocity (restored by reset) [-]
string parameters_json     # every ROS parameter of the node, as one JSON object
