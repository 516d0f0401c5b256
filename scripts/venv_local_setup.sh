# This virtual environment as a ROS 2 underlay, as /opt/ros/jazzy/local_setup.sh
# is for a ROS installation: `make setup` copies this file to .venv/local_setup.sh
# and .venv/local_setup.bash with @VENV@ replaced by the venv's path.  Sourcing it
# puts the ros-jazzy-* wheels' prefix on AMENT_PREFIX_PATH and the venv's python3
# (with rclpy) first on PATH.  A colcon workspace built with it sourced chains it
# from its install/setup.bash, so that a plain `source install/setup.bash` is
# enough later (docs/ros-workspace.md).
_cdpr_venv="@VENV@"
case ":${AMENT_PREFIX_PATH:-}:" in
  *":${_cdpr_venv}:"*) ;;
  *) export AMENT_PREFIX_PATH="${_cdpr_venv}${AMENT_PREFIX_PATH:+:${AMENT_PREFIX_PATH}}" ;;
esac
case ":${PATH:-}:" in
  *":${_cdpr_venv}/bin:"*) ;;
  *) export PATH="${_cdpr_venv}/bin${PATH:+:${PATH}}" ;;
esac
unset _cdpr_venv
