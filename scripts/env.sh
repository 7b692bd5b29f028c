# shellcheck shell=bash
# Environment of the cpgwalk workspace. Source it (bash), from any working directory:
#
#   source scripts/env.sh
#
# It puts the venv (the ROS 2 Jazzy wheels, colcon, numpy, ...) and the workspace's
# install/ overlay on PATH, PYTHONPATH, AMENT_PREFIX_PATH, CMAKE_PREFIX_PATH and
# LD_LIBRARY_PATH, and sets the ROS defaults this project runs with. Where a real ROS 2
# Jazzy is installed (/opt/ros/jazzy), that is sourced first and the venv only adds the
# Python packages on top of it (scripts/setup makes that venv with system site packages).
#
# Knobs (environment, all optional):
#   CPGWALK_VENV        venv folder (default: ~/.cache/cpgwalk/venv-<sha256(requirements)[:12]>)
#   CPGWALK_PYTHON      interpreter scripts/setup makes the venv with (default: python3)
#   CPGWALK_SYSTEM_ROS  1: use /opt/ros/jazzy, 0: use the PyPI wheels (default: 1 if it exists)
#   CPGWALK_ENV_PATHS_ONLY=1  only compute the CPGWALK_* paths, change nothing else
#   CPGWALK_ENV_NO_OVERLAY=1  do not source install/setup.bash (scripts/setup, before colcon)

# The repository is the parent of this file's folder (symlinks resolved).
CPGWALK_ROOT="$(cd "$(dirname "$(readlink -f "${BASH_SOURCE[0]}")")/.." && pwd)"
export CPGWALK_ROOT

if [[ -z "${CPGWALK_SYSTEM_ROS:-}" ]]; then
  if [[ -f /opt/ros/jazzy/setup.bash ]]; then CPGWALK_SYSTEM_ROS=1; else CPGWALK_SYSTEM_ROS=0; fi
fi
export CPGWALK_SYSTEM_ROS

# The venv is keyed by the requirements file, so fresh clones share it and an edited
# requirements file gets a new one. With system ROS it is a different venv (other Python,
# system site packages, no ros-* wheels), hence the suffix. A CPGWALK_VENV set by the user
# is kept; one this file derived earlier (CPGWALK_VENV_AUTO) is derived again, so a shell
# that sourced this before requirements.txt changed does not keep the old venv.
_cpgwalk_auto="$HOME/.cache/cpgwalk/venv-$(sha256sum "$CPGWALK_ROOT/requirements.txt" | cut -c1-12)"
if [[ "$CPGWALK_SYSTEM_ROS" == 1 ]]; then _cpgwalk_auto="$_cpgwalk_auto-sysros"; fi
if [[ -z "${CPGWALK_VENV:-}" || "$CPGWALK_VENV" == "${CPGWALK_VENV_AUTO:-}" ]]; then
  CPGWALK_VENV="$_cpgwalk_auto"
  export CPGWALK_VENV_AUTO="$_cpgwalk_auto"
fi
unset _cpgwalk_auto
export CPGWALK_VENV
# Written by scripts/setup after a complete install, and after a successful build.
# shellcheck disable=SC2034  # read by the scripts that source this file
CPGWALK_VENV_STAMP="$CPGWALK_VENV/.cpgwalk-installed"
# shellcheck disable=SC2034
CPGWALK_BUILD_STAMP="$CPGWALK_ROOT/build/.cpgwalk-build-stamp"

if [[ "${CPGWALK_ENV_PATHS_ONLY:-0}" != 1 ]]; then

  # Prepend a folder to a colon-separated variable, once.
  _cpgwalk_prepend() {
    local var="$1" dir="$2" cur="${!1:-}"
    case ":$cur:" in
      *":$dir:"*) ;;
      *) export "$var=$dir${cur:+:$cur}" ;;
    esac
  }

  # ROS' and colcon's setup scripts read unset variables and are not written for errexit:
  # source them with `set +eu`, then restore the caller's options.
  _cpgwalk_source() {
    local opts="$-"
    set +eu
    # shellcheck disable=SC1090
    source "$1"
    if [[ $opts == *e* ]]; then set -e; fi
    if [[ $opts == *u* ]]; then set -u; fi
    return 0
  }

  if [[ "$CPGWALK_SYSTEM_ROS" == 1 ]]; then
    _cpgwalk_source /opt/ros/jazzy/setup.bash
  fi

  export VIRTUAL_ENV="$CPGWALK_VENV"
  _cpgwalk_prepend PATH "$CPGWALK_VENV/bin"

  if [[ "$CPGWALK_SYSTEM_ROS" != 1 ]]; then
    # The wheels install a ROS prefix (share/, lib/, include/) into the venv itself.
    _cpgwalk_prepend AMENT_PREFIX_PATH "$CPGWALK_VENV"
    _cpgwalk_prepend CMAKE_PREFIX_PATH "$CPGWALK_VENV"
    # Shared libraries: the venv's lib/ plus the vendored ros_*.libs folders. This is what
    # the ros_wheels_bootstrapper .pth would do by re-executing every Python start; doing
    # it here also serves CMake, the linker and non-Python processes, and the marker
    # tells the bootstrapper it is done.
    for _cpgwalk_d in "$CPGWALK_VENV"/lib/python3.*/site-packages/ros_*.libs; do
      if [[ -d "$_cpgwalk_d" ]]; then _cpgwalk_prepend LD_LIBRARY_PATH "$_cpgwalk_d"; fi
    done
    unset _cpgwalk_d
    _cpgwalk_prepend LD_LIBRARY_PATH "$CPGWALK_VENV/lib"
    export _ROS_WHEELS_BOOTSTRAP_COMPLETE=1
  fi

  # The workspace overlay (cpgwalk_common, cpg_controller, walker_sim), once built; its
  # setup.bash sources its underlay, the message packages' install in the user's cache
  # (scripts/setup), named in build/.cpgwalk-msgs-prefix.
  if [[ "${CPGWALK_ENV_NO_OVERLAY:-0}" != 1 && -f "$CPGWALK_ROOT/install/setup.bash" ]]; then
    if [[ -f "$CPGWALK_ROOT/build/.cpgwalk-msgs-prefix" ]]; then
      CPGWALK_MSGS_PREFIX="$(cat "$CPGWALK_ROOT/build/.cpgwalk-msgs-prefix")"
      export CPGWALK_MSGS_PREFIX
      touch "$CPGWALK_MSGS_PREFIX" 2>/dev/null || true     # (used: kept by setup's pruning)
    fi
    _cpgwalk_source "$CPGWALK_ROOT/install/setup.bash"
  fi

  # numba's on-disk cache is checked against the kernel's own file only, not against the
  # constants it takes from other modules (the state and parameter layouts): a layout
  # changed by an update would run stale machine code with the old offsets. So the cache
  # folder is keyed by the sources the kernels are built from (and the venv, numba's
  # version), in the user's cache beside the venv: every clone of the same sources shares
  # it (cpgwalk_common.numba_cache files kernels by their path inside the workspace). The
  # eight folders used last are kept; CPGWALK_NUMBA_CACHE=DIR puts it elsewhere.
  _cpgwalk_kernels="$(cat "$CPGWALK_ROOT"/walker_sim/walker_sim/core/*.py \
    "$CPGWALK_ROOT"/walker_sim/walker_sim/loop/*.py \
    "$CPGWALK_ROOT"/cpg_controller/cpg_controller/core/*.py 2>/dev/null \
    | sha1sum | cut -c1-12)"
  _cpgwalk_numba="${CPGWALK_NUMBA_CACHE:-$HOME/.cache/cpgwalk/numba}"
  export NUMBA_CACHE_DIR="$_cpgwalk_numba/$(basename "$CPGWALK_VENV")-$_cpgwalk_kernels"
  export NUMBA_CACHE_LOCATOR_CLASSES="cpgwalk_common.numba_cache.WorkspaceCacheLocator,UserProvidedCacheLocator,InTreeCacheLocator,UserWideCacheLocator,IPythonCacheLocator,ZipCacheLocator"
  if mkdir -p "$NUMBA_CACHE_DIR" 2>/dev/null; then
    touch "$NUMBA_CACHE_DIR" 2>/dev/null || true
    # (ls -t: most recently used first; the ninth and later go)
    ls -1dt "$_cpgwalk_numba"/*/ 2>/dev/null | tail -n +9 | while read -r _cpgwalk_d; do
      rm -rf -- "$_cpgwalk_d" 2>/dev/null || true
    done
  fi
  # (the clone's own cache of before, .cache/numba, is no longer read)
  rm -rf -- "$CPGWALK_ROOT/.cache/numba" 2>/dev/null || true
  unset _cpgwalk_kernels _cpgwalk_d _cpgwalk_numba
  export ROS_LOG_DIR="${ROS_LOG_DIR:-$CPGWALK_ROOT/.cache/ros_log}"
  export RMW_IMPLEMENTATION="${RMW_IMPLEMENTATION:-rmw_fastrtps_cpp}"
  export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"

  unset -f _cpgwalk_prepend _cpgwalk_source
fi
