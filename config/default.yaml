# Parameters of the bistable_sim node with the paper's defaults.
#   sim_node --ros-args --params-file config/default.yaml
# Dimensionless model parameters follow the paper (tau = omega*t, z = x/h, forces in k*h).
# Floating-point parameters must be written with a decimal point (ROS parameters are typed).
bistable_sim:
  ros__parameters:
    zeta: 0.01             # damping ratio c/(m*omega)
    alpha: 3.0             # spring pre-compression ratio a0/h
    normal_load: 1.0       # n = N/(k*h), at start and after reset
    belt_speed: 0.1        # V = v_b/(omega*h), at start and after reset (stick-slip regime)
    mu_s: 0.6              # static friction coefficient
    mu_k: 0.3              # kinetic friction coefficient
    d: 20.0                # Stribeck decay rate
    omega: 10.0            # sqrt(k/m) [rad/s]
    h: 0.05                # pivot height [m]
    z0: 3.2                # initial position, near the right equilibrium (z = 3.168)
    z_dot0: 0.0            # initial velocity
    sample_rate: 200.0     # state samples per simulated second [Hz]
    real_time_factor: 1.0  # 1 = real time, k = k times faster, 0 = as fast as possible
    publish_clock: true    # publish /clock for nodes on use_sim_time
    record: true           # record a rosbag2 MCAP bag
    bag_dir: bags          # bags go to bag_dir/bistable_sim_YYYYmmdd_HHMMSS
    bag_name: ""           # or a fixed bag folder name (one path component: no '/', not '.' or '..')
    scenario: ""           # a scenario file (config/scenarios/*.yaml) scripting the run, or none
    exit_at_end: false     # stop the node when the scenario's duration is reached
    recording_queue_mib: 64.0  # recorder queue bound [MiB]: the run waits for the recorder beyond it
    recording_queue_s: 0.1     # simulated seconds not yet in the file (what a SIGKILL may lose), at most
    record_malformed: true     # keep command payloads that are not valid Float64 on <topic>/malformed
    start_paused: false    # start paused; the pause service (false) starts the run
    foxglove_port: 0       # Foxglove WebSocket live view on this port (e.g. 8765); 0 = off
    foxglove_address: "127.0.0.1"  # address the live view binds to (0.0.0.0: every interface)
