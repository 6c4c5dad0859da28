# Parameters of planner_node (ROS 2 parameter file) and of cdpr_planner.PlannerConfig.
# Load with:  ros2 run cdpr_planner planner_node --ros-args --params-file config/planner.yaml
# or in Python:  PlannerConfig.from_yaml("config/planner.yaml")
# PlannerConfig holds these flat names in groups (space, validity, request, sampling, search,
# simplify, optimize, postprocess, timing: one per pipeline stage; docs/planner.md "The pipeline").
# Table I of Mishra, Métillon, Caro (ICRA 2021) gives D_N, ε, δ, λ, D_min and P_g; the other
# values are ours (see docs/planner.md). Units: m, rad, s.
planner_node:
  ros__parameters:
    # --- node only (ignored by PlannerConfig)
    scenario: icra2021            # default scenario (config/scenarios/<name>.yaml)
    robot_file: ""                # "" = config/robot/icra2021_8cable.yaml; or a name of config/robot/ (cogiro, ipanema1, caroca, icra2021_8cable_fast = fast winches, ...), a YAML path, caspr:<robot>_bodies.xml (docs/robot_model.md)
    progress_rate: 2.0            # /cdpr/plan_progress messages per second while planning [Hz]
    frame_id: cdpr_base
    max_time_limit: 300.0         # a request time_limit is clamped to [0.001, this] [s]
    max_extra_obstacles: 256      # a request with more extra_obstacles is refused (MALFORMED_REQUEST)
    # --- Table I
    neighbor_radius: 0.15         # D_N [m]: choose-parent and rewire radius (pose metric)
    goal_tolerance: 0.15          # ε [m]: goal region, platform-centre distance
    goal_angle_tolerance: 0.19634954084936207   # δ = π/16 [rad]: goal region, rotation angle
    transition_ratio: 0.05        # λ of the transition law (eqs. 12-13)
    d_min: 0.05                   # D_min [m] of the AFG distance law (eq. 15)
    goal_bias: 0.7                # P_g: probability that the AFG centre is the goal
    # --- AFG details
    d_max: 0.0                    # D_max [m]; 0 = the frame's largest extent (paper)
    direction_mode: paper         # paper: psi, phi ~ U(0, 2π) as in eq. 14; sphere: uniform directions
    sampler: afg                  # afg (paper) | uniform (plain RRT* baseline)
    uniform_goal_bias: 0.05       # uniform sampler only: probability of drawing the goal itself
    sample_max_tries: 64          # rejection-sampling attempts per iteration
    sample_batch: 32              # candidates drawn and checked per vectorized batch
    # --- completeness (not in the paper; docs/planner.md "Bidirectional growth")
    goal_tree: false              # true: also grow a tree from the goal and join the two (RRT-Connect style); false = the paper's single tree
    connect_distance: 0.5         # goal_tree: join a new node to the other tree's nearest node within this (pose metric) [m]
    # --- RRT*
    rotation_mode: yaw            # yaw: rotation about z only (paper) | full: 6-DoF
    angle_weight: 0.25            # w [m/rad] in the pose metric d = |Δp| + w |Δθ|
    min_step: 0.04                # shortest transition step [m] (λ·d is stretched up to it); Table II (bench_table2) keeps 0.02
    max_step: 0.30                # longest transition step [m], in [min_step, 10] (docs/planner.md "Parameters": every range)
    lazy_motion_checks: true      # true: motion-check new tree edges in batches (and a goal path before it is accepted); false: one by one at insertion
    motion_check_batch: 16        # lazy mode: pending edges per batch motion check
    edge_cost_screening: true     # true: margin-evaluate only the candidate edges whose estimated cost could decide choose-parent or a rewire (same tree); false: every candidate edge (Algorithm 1 literally)
    edge_cost_slack: 1.0          # screening: the estimate's error bound per squared edge length [1/m] (docs/planner.md "Edge-cost screening")
    edge_resolution: 0.01         # spacing of γC checks along an edge [m]
    capacity_threshold: 0.0       # required normalized γC on states and edges (0 = wrench feasible)
    wrench_space: full            # γC in the full 6-D wrench space | task (fx, fy, fz, mz: the paper's 4-DOF)
    objective: combined           # combined | capacity | dexterity | length
    length_weight: 0.1            # η: cost per metre added to the margin-deficit integral
    anytime: false                # false: stop at the first solution (paper)
    time_limit: 30.0              # planning time limit [s]
    max_iterations: 20000         # hard cap on iterations
    # --- request validation
    quaternion_tolerance: 0.001   # | |q| - 1 | beyond this is a malformed request
    tilt_tolerance: 0.001         # tilt about x/y beyond this [rad] is malformed in yaw mode
    # --- post-processing (§IV-E)
    shortcut: true
    spline: true
    check_step: 0.005             # dense re-check spacing of the smoothed path [m]
    output_step: 0.01             # spacing of the smoothed path samples [m]
    max_refinements: 6            # knot-insertion rounds before a segment falls back to a line
    # --- path optimizer (margin objectives; `length` keeps the shortest path; docs/planner.md)
    optimize: true                # raise the objective's margin index along the smoothed path
    optimize_length_slack: 0.2    # κ: optimized length <= (1 + κ) x the unoptimized length
    optimize_length_weight: 0.1   # w: maximize mean γ − w (L/L0 − 1)
    optimize_waypoints: 3         # interior waypoints the optimizer moves (at least)
    optimize_probe_step: 0.1      # spacing of the optimizer's margin probes [m]
    optimize_max_iterations: 10   # SLSQP iterations (10: the same γC gain as 15 on icra2021 seeds 1-8, 30 % less time)
    optimize_capacity_margin: 0.02  # probes keep γC >= capacity_threshold + this
    postprocess_time_limit: 10.0  # wall-clock budget [s] of post-processing + clearance statistics (POSTPROCESS_FAILED beyond)
    # --- time parameterization
    trajectory_rate: 100.0        # cable trajectory sampling rate [Hz]
    speed_scale: 0.95             # fraction of the cable speed limit used
    acceleration_scale: 0.95      # fraction of the cable acceleration limit used
    timing_method: toppra         # toppra: TOPP-RA under cable limits + tension bounds (platform dynamics) | kinematic: cable limits only (old)
    tension_margin: 0.5           # planned tensions stay in [t_min + margin, t_max - margin] [N]
    tension_speed_margin: 1.0     # the margin grows by this * (path speed)^2 [N s^2/m^2]
    tension_margin_reference: 86.0  # the two margins above are for a robot of this t_max [N] and scale with t_max / this (CoGiRo, 5000 N: 29 N); 0 = absolute
    timing_smoothing: 0.1         # moving-average window of the time law: continuous acceleration [s]
    timing_grid_step: 0.02        # TOPP-RA grid spacing along the path (pose metric) [m]; every 100 Hz sample is still verified (issue 24: 2 cm, durations within 0.2 % of 1 cm, timing ~1.5x faster)
