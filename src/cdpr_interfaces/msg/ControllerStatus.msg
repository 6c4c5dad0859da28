# State of the simulated cable-length controller (cdpr_controller_sim).
std_msgs/Header header

uint8 STATE_IDLE=0        # holding the current pose, no trajectory
uint8 STATE_RUNNING=1     # executing a trajectory
uint8 STATE_SUCCEEDED=2   # last trajectory finished
uint8 STATE_FAULTED=3     # stopped on a fault (see active_faults): braking to rest, then holding there
uint8 STATE_STOPPING=4    # a commanded stop (cancel, tolerance abort, scene change) decelerating to rest
uint8 STATE_STOPPED=5     # the last trajectory was stopped before its end; holding where it came to rest
uint8 state
string state_name         # IDLE | RUNNING | SUCCEEDED | FAULTED | STOPPING | STOPPED

float64 progress          # fraction of the trajectory's duration executed, 0..1
float64 sim_time          # simulated time since the trajectory started [s]
float64 tracking_error_rms  # cable-length tracking error, RMS over cables and time [m]
float64 tracking_error_max  # max |l_desired - l_measured| over cables and time [m]
float64 min_tension       # over cables and time [N]
float64 max_tension       # [N]
string[] active_faults    # e.g. "SLACK_CABLE cable_3", "OVER_TENSION cable_1", "COLLISION cable_2/box_07",
                          # "TRACKING_ERROR", "MALFORMED_TRAJECTORY: <reason>", "INTERNAL_ERROR"
uint32 trajectories_refused  # trajectories refused since the node started (malformed, busy, stale)
string last_refusal       # the latest refusal, e.g. "BUSY: another trajectory is running",
                          # "STALE_TRAJECTORY: ...", "MALFORMED_TRAJECTORY: <reason>: <detail>"; "" = none
uint32 scene_version      # version of the planning scene the collision monitor checks against (0 = the scenario file)
string last_scene_stop    # the latest stop for a scene change: "SCENE_CHANGED: scene v<N>: obstacle '<id>' is on the
                          # remaining trajectory at ..."; "" = none since the node started

# End-of-run comparison of the executed path with the planned one (paper §V-B), valid when
# state is SUCCEEDED or FAULTED after motion. Clearances are minima along the path [m].
bool comparison_valid
float64 planned_mean_capacity
float64 executed_mean_capacity
float64 planned_mean_dexterity
float64 executed_mean_dexterity
float64 planned_min_cable_obstacle_clearance
float64 executed_min_cable_obstacle_clearance
float64 planned_min_platform_obstacle_clearance
float64 executed_min_platform_obstacle_clearance
