# Statistics of one planning request. Times in seconds (wall clock), lengths in metres.
uint32 seed                       # the seed actually used (a random one when the request said 0)
string objective                  # combined | capacity | dexterity | length
uint32 iterations                 # RRT* iterations (samples drawn, accepted or not)
uint32 tree_size                  # nodes in the tree when planning stopped
uint64 state_checks               # state validity checks (collision + wrench feasibility)
uint64 motion_checks              # motion (edge) validity checks
uint64 margin_evaluations         # poses at which gammaC/gammaD were evaluated
float64 planning_time             # AFG-RRT* search [s]
float64 postprocess_time          # shortcut + spline + re-check [s]
float64 timing_time               # time parameterization [s]
float64 total_time                # whole request [s]
float64 best_cost                 # cost of the raw path under the objective
uint32 raw_path_nodes             # poses in the raw path
uint32 smoothed_path_nodes        # poses in the shortcut path (spline knots)
float64 raw_path_length           # platform-centre path length of the raw path [m]
float64 path_length               # platform-centre path length of the smoothed path [m]
float64 trajectory_duration       # duration of the cable-length trajectory [s]
float64 mean_capacity             # along the smoothed path (normalized gammaC)
float64 min_capacity
float64 mean_dexterity
float64 min_dexterity
float64 mean_global_index
float64 min_cable_obstacle_clearance     # along the smoothed path [m]
float64 min_platform_obstacle_clearance  # [m]
float64 min_cable_cable_clearance        # [m]
uint32 scene_version                     # version of the planning scene the plan used (0 = the scenario file, no scene owner)
