# Parameters of the cdpr_workspace node (`cdpr-workspace serve --params FILE`).
# SI units: metres, newtons, seconds.
/**/cdpr_workspace:                        # any namespace (launch namespace:=crane1)
  ros__parameters:
    robot_file: ""                        # empty: the built-in MARIONET-CRANE
    frame_id: world                       # frame of ~/border (REP 103)
    default_alpha: 0.01                   # m, requests with alpha = 0
    default_conditions: [tension, ground] # requests naming no condition
    max_poses: 500000                     # pose budget per cross-section
    time_budget: 0.0                      # s per cross-section; 0: none
    section_threads: 1                    # cores a section takes; the rest serve check_pose
    record: false                         # `serve --record DIR` turns it on
    bag_directory: bags
    compute_on_start: true                # the paper's case 3, published on start
