# Parameters of cdpr_bringup recorder_node (ros2 run cdpr_bringup recorder_node --ros-args --params-file config/recorder.yaml).
# bag_name / output_dir are normally given by bringup / demo on the command line.
recorder_node:
  ros__parameters:
    bag_name: ""                  # "" = run_<YYYYmmdd_HHMMSS>
    output_dir: ""                # "" = $CDPR_RUNS_DIR or ./runs
    topic_prefixes: ["/cdpr/"]    # record every topic starting with one of these
    extra_topics: ["/clock", "/diagnostics"]
    exclude_topics: [""]          # never record these ("" = none)
    discovery_period: 0.2         # topic discovery period [s]
    subscription_depth: 2000      # keep-last depth of the recorder's subscriptions: 20 s of a 100 Hz topic, so a
                                  # recorder starved of CPU (or a controller at real_time_factor 0) loses nothing
    chunk_size: 262144            # close an MCAP chunk above this size [bytes]
    chunk_interval: 0.5           # ... or after this long [s]: bounds what a SIGKILL can lose
    expected_topics: [""]         # print "recorder_node subscribed to every expected topic" once all have a
                                  # matched publisher (bringup/demo pass the suite's topics; "" = none)
    compression: "none"           # none | lz4 (ros2 bag reads both)
