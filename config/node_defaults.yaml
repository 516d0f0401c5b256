# The node's defaults (the parameter table of docs/ros.md): what
# `ros2 launch cdpr_workspace workspace.launch.py` starts with.  `make run`
# uses config/cdpr_workspace.yaml instead (a 1 cm start-up section of the
# paper's case 3).  SI units: metres, newtons, seconds.
/**/cdpr_workspace:                        # any namespace (launch namespace:=crane1)
  ros__parameters:
    robot_file: ""                        # empty: the built-in MARIONET-CRANE
    frame_id: world                       # frame of ~/border (REP 103)
    default_alpha: 0.05                   # m, requests with alpha = 0
    default_conditions: [tension, ground] # requests naming no condition
    max_poses: 500000                     # pose budget per cross-section
    time_budget: 0.0                      # s per cross-section; 0: none
    section_threads: 1                    # cores a section takes; the rest serve check_pose
    record: false
    bag_directory: bags
    compute_on_start: false
    warm_up: true                         # compiled paths run once before serving
    atlas_schedulers: [""]                # Dask schedulers an atlas goal may name: none
