# Scenario line_ft_bias: the line task (scenarios/line.yaml) with a real F/T sensor's bias, 5 N
# along the sensor's z, the axis that is u1 (into the wall) at the task pose (issue 22).
# Run: puma_launch scenarios/line_ft_bias.yaml [--algorithm LAW]
# Untared (tare_at_start: false, below) the admittance law settles 5 N off F_D: the bias reads
# as F 5 N lower (F = m_t g - R f_s), so the law presses 20 N. With tare_at_start: true the
# controller zeroes the reading on the run's first samples at rest (the arm starts 15 cm off
# the wall) and the force settles on F_D = 15 N; a running controller tares on request with
#   ros2 service call /force_controller/zero_ft_sensor std_srvs/srv/Trigger   (or any rclpy client)
# (at rest and out of contact only; refused, with the reason, otherwise).
puma_sim:
  ros__parameters:
    mode: lockstep
    lockstep_wait_for: ["force_controller", "trajectory"]
    control_period: 0.002   # s, as scenarios/line.yaml
    surface: planar
    duration: 7.0   # s
    ft_bias: [0.0, 0.0, 5.0, 0.0, 0.0, 0.0]   # N, N m (sensor frame); the thesis' sensor has none
    ft_drift_rate: [0.0, 0.0, 0.0, 0.0, 0.0, 0.0]   # N/s, N m/s: no drift here

force_controller:
  ros__parameters:
    algorithm: admittance
    input_wait_timeout: 30.0   # s: in lockstep, wait for late inputs rather than hold
    tare_at_start: false       # true: zero the reading before the task (first samples at rest)

trajectory:
  ros__parameters:
    task: line
    duration: 6.0   # s
    desired_force: 15.0   # N
