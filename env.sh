# shellcheck shell=bash
# Source me:  source env.sh   (bash or zsh; run `make setup` once first)
#
# Gives this shell the project's environment:
#   - the .venv (ROS 2 Jazzy wheels, colcon, numpy/scipy/fcl, pytest) activated;
#   - the colcon workspace install/ sourced (cdpr_interfaces and the four Python packages),
#     with the venv prefix after it on AMENT_PREFIX_PATH / CMAKE_PREFIX_PATH;
#   - LD_LIBRARY_PATH holding both the venv's ROS libraries and install/*/lib (our interface
#     typesupport libraries), with _ROS_WHEELS_BOOTSTRAP_COMPLETE=1 so Python does not re-exec
#     itself (the wheels' bootstrapper would otherwise do that on every start);
#   - DDS settings: RMW_IMPLEMENTATION=rmw_fastrtps_cpp, ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST,
#     ROS_DOMAIN_ID kept if set, else 0 (the ROS default);
#   - the console scripts of install/<pkg>/lib/<pkg> on PATH (cdpr-replay, cdpr-review, ...).
# `deactivate` leaves the venv but not the rest; open a new shell to undo it all.

if [ -n "${BASH_VERSION:-}" ]; then
    _cdpr_root="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
    _cdpr_shell=bash
elif [ -n "${ZSH_VERSION:-}" ]; then
    # shellcheck disable=SC2296
    _cdpr_root="$(cd "$(dirname "${(%):-%x}")" && pwd)"
    _cdpr_shell=zsh
else
    echo "env.sh: source it from bash or zsh" >&2
    return 1 2>/dev/null || exit 1
fi

if [ ! -x "$_cdpr_root/.venv/bin/python" ] || [ ! -f "$_cdpr_root/install/setup.$_cdpr_shell" ]; then
    echo "env.sh: no .venv or install/ in $_cdpr_root yet: run 'make setup' first" >&2
    unset _cdpr_root _cdpr_shell
    return 1 2>/dev/null || exit 1
fi

# Variables inherited from another ROS environment (a sourced /opt/ros, another venv) would make
# this one load foreign libraries or packages.
unset _ROS_WHEELS_BOOTSTRAP_COMPLETE AMENT_PREFIX_PATH CMAKE_PREFIX_PATH COLCON_PREFIX_PATH \
      PYTHONPATH LD_LIBRARY_PATH ROS_DISTRO ROS_VERSION ROS_PYTHON_VERSION

# shellcheck disable=SC1091
. "$_cdpr_root/.venv/bin/activate"
# shellcheck disable=SC1090
. "$_cdpr_root/install/setup.$_cdpr_shell"

export AMENT_PREFIX_PATH="${AMENT_PREFIX_PATH:+$AMENT_PREFIX_PATH:}$VIRTUAL_ENV"
export CMAKE_PREFIX_PATH="${CMAKE_PREFIX_PATH:+$CMAKE_PREFIX_PATH:}$VIRTUAL_ENV"

# What ros_wheels_bootstrapper would add: <venv>/lib and site-packages/ros_*.libs.
_cdpr_ld="$VIRTUAL_ENV/lib"
for _cdpr_d in "$VIRTUAL_ENV"/lib/python3.*/site-packages/ros_*.libs; do
    [ -d "$_cdpr_d" ] && _cdpr_ld="$_cdpr_ld:$_cdpr_d"
done
export LD_LIBRARY_PATH="${LD_LIBRARY_PATH:+$LD_LIBRARY_PATH:}$_cdpr_ld"
export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1

for _cdpr_d in "$_cdpr_root"/install/cdpr_*/lib/cdpr_*; do
    [ -d "$_cdpr_d" ] && PATH="$_cdpr_d:$PATH"
done
export PATH

export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
export ROS_DOMAIN_ID="${ROS_DOMAIN_ID:-0}"
export CDPR_ROOT="$_cdpr_root"

case "$-" in
    *i*) echo "cdpr-afg env: $(python --version 2>&1), workspace $CDPR_ROOT/install, ROS_DOMAIN_ID=$ROS_DOMAIN_ID" ;;
esac
unset _cdpr_root _cdpr_shell _cdpr_ld _cdpr_d
