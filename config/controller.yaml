# Parameters of controller_node (cdpr_controller_sim): virtual prototype, cable-length PID,
# fault limits and node rates. Units: SI (m, s, kg, N, N m, rad). The core library reads the
# same file through cdpr_controller_sim.ControllerConfig.from_yaml. See docs/controller.md.
#
# Sign conventions: drum angle θ increases when cable is paid out; motor torque τ > 0 reels in
# (holding a tension t needs τ = ρ t). Length error e = λ_ref − λ_measured.
controller_node:
  ros__parameters:
    # ---- node ------------------------------------------------------------------------------
    robot_file: ""              # robot description; "" = config/robot/icra2021_8cable.yaml; or a name of config/robot/, a YAML path, caspr:<robot>_bodies.xml (docs/robot_model.md)
    scenario: "icra2021"        # config/scenarios/<name>.yaml: obstacles + start pose (held until a trajectory arrives); "none" = no obstacles, no collision monitoring; unknown name = exit with an error
    real_time_factor: 4.0       # simulated seconds per wall second; 0 = as fast as possible
    joint_state_rate: 100.0     # /cdpr/joint_states and /cdpr/platform_pose [Hz, sim time]
    status_rate: 10.0           # /cdpr/controller_status and /diagnostics [Hz, sim time]
    clock_rate: 100.0           # /clock [Hz, sim time]
    stream_depth: 2000          # 1..1000000; keep-last depth of /cdpr/joint_states, /cdpr/platform_pose and /clock (reliable): also the resend buffer, so a subscriber (the recorder) that stalls for less than this many messages loses none (20 s at 100 Hz; 3 s at real_time_factor 0)
    frame_id: "cdpr_base"       # frame of /cdpr/platform_pose
    execute_latched_trajectory: false  # run a trajectory published before this node started (a latched one of an earlier session)? false = refuse it (STALE_TRAJECTORY)
    feedback_rate: 25.0         # FollowCableTrajectory feedback [Hz, sim time] (100 Hz of wall time at real_time_factor 4)
    max_trajectory_points: 20000  # more points: refused at once (MALFORMED_TRAJECTORY: too many points), from the message header, before deserialization

    # ---- goals (/cdpr/follow_cable_trajectory): default tolerances, FollowJointTrajectory's meaning; 0 = not checked
    path_position_tolerance: 0.01      # |desired - actual| cable length while running [m] -> PATH_TOLERANCE_VIOLATED (and a stop)
    path_velocity_tolerance: 0.0       # [m/s]
    path_acceleration_tolerance: 0.0   # [m/s^2]
    goal_position_tolerance: 0.005     # at and after the end [m]
    goal_velocity_tolerance: 0.01      # [m/s]
    goal_acceleration_tolerance: 0.0   # [m/s^2]
    goal_time_tolerance: 0.5           # time after the end to get inside the goal tolerance, else GOAL_TOLERANCE_VIOLATED [s]

    # ---- stops (docs/controller.md "Stops")
    stop_time: 1.0              # a cancel, a tolerance abort or a fault brings the platform to rest within this [s] (0.75 s at the default robot's full cable speed)
    collision_stop_time: 0.1    # a COLLISION stops harder, within this [s]; 0 = hold the measured pose at once

    # ---- scaling to the robot (docs/controller.md "Scaling to the robot") ----------------------
    # The winch, cable and PID numbers below are tuned for a robot of t_max = reference_max_tension
    # (the default robot's 86 N). For another robot, torque_limit, rotor_inertia, viscous_friction,
    # cable_ea, cable_specific_damping, kp, ki, kd and feedforward_reference_tension are multiplied
    # by s = t_max / reference_max_tension (drum_radius, rates and fault limits stay).
    scale_to_robot: true        # false = use the numbers below as they are, for any robot
    reference_max_tension: 86.0 # t_max [N] of the robot the numbers below are tuned for

    # ---- integration / control ---------------------------------------------------------------
    control_rate: 1000.0        # PID and RK4 step rate [Hz] (>= 1000); dt = 1/control_rate

    # ---- winches (same for all 8) ------------------------------------------------------------
    drum_radius: 0.025          # ρ [m]
    rotor_inertia: 0.0002       # J, motor + gearbox reflected to the drum shaft [kg m^2] (≈ 0.32 kg of cable-side mass)
    viscous_friction: 0.002     # b [N m s/rad]
    torque_limit: 4.0           # |τ| max [N m] (160 N of cable pull at ρ = 25 mm, > t_max so over-tension is reachable)

    # ---- cables (Kelvin–Voigt, unilateral; pulleys ignored) -----------------------------------
    cable_ea: 20000.0           # effective axial stiffness EA [N]; cable stiffness k_i = EA / λ_i (≈ 4–13 kN/m here)
    cable_specific_damping: 60.0  # C [N s]; cable damping c_i = C / λ_i [N s/m]

    # ---- PID per cable on the length error -> torque ------------------------------------------
    kp: 150.0                   # [N m / m]   (6 kN/m of cable-side stiffness at ρ = 25 mm)
    ki: 1500.0                  # [N m / (m s)]
    kd: 3.0                     # [N m s / m]
    gravity_feedforward: true   # add ρ t_ff, t_ff a feasible tension distribution of the weight
    inertial_feedforward: true  # t_ff also balances −M a of the planned acceleration
    planned_tension_feedforward: true   # t_ff = the trajectory's planned tensions (JointTrajectory effort) when present
    winch_feedforward: true     # add −(J/ρ) λ̈_ref − (b/ρ) λ̇_ref (rotor inertia and friction)
    stretch_compensation: true  # encoder reference λ_ref = l_ref / (1 + t_ff / EA)
    feedforward_reference_tension: 0.0   # t_ref of the distribution [N]; 0 = (t_min + t_max) / 2
    feedforward_tension_margin: 0.5      # the controller's own distributions (hold, feed-forward without planned tensions) stay in [t_min + margin, t_max - margin] where they can [N]; scales with the robot like the planner's tension_margin

    # ---- faults --------------------------------------------------------------------------------
    slack_debounce: 0.02        # tension < t_min for longer than this -> SLACK_CABLE [s]
    over_tension_debounce: 0.0  # tension > t_max for longer than this -> OVER_TENSION [s]
    tracking_error_limit: 0.02  # |λ_ref − λ| above this -> TRACKING_ERROR [m]
    collision_check_rate: 50.0  # collision check of the executed pose [Hz]; 0 = off
    trajectory_start_tolerance: 0.005        # first point vs current cable lengths [m]
    trajectory_consistency_tolerance: 0.01   # trajectory positions vs lengths of its poses [m]
    max_trajectory_duration: 600.0  # longer trajectories are refused (MALFORMED_TRAJECTORY: duration over the cap) [s]
    limit_tolerance: 0.1        # cable speeds/accelerations (and length rates) may exceed the robot's max_speed/max_acceleration by this fraction; .inf = no check
    collision_recovery: true    # after a COLLISION: accept a trajectory from the collided pose whose clearance never decreases (see docs/controller.md)

    # ---- run / report ------------------------------------------------------------------------
    settle_time: 0.5            # hold the final point this long before SUCCEEDED [s]
    fault_hold_time: 0.2        # after a fault stop, simulate the hold this long before the run is reported finished [s]
    log_rate: 100.0             # executed-path recording rate [Hz]
    comparison_max_samples: 300 # poses per path in the executed-vs-planned margin/clearance comparison
