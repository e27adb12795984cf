#!/usr/bin/env bash
# Build the ROS 2 interface packages in interfaces/ into the project venv (plain CMake).
#
#   scripts/build_interfaces.sh [VENV]        (default: .venv; `make setup` calls it)
#
# Needs the `ros` extra installed in the venv (rclpy, common interfaces and the rosidl
# build tools from PyPI: pip install -e '.[ros]'); without rclpy it says so and exits 0,
# so a core-only setup still works.
#
# - vision_msgs and tf2_msgs are built only where no such package is importable (a real
#   ROS install provides them); vlaskills_interfaces always.
# - Idempotent: a package is rebuilt only when its sources or the installed ros-* wheels
#   changed (a stamp in <venv>/share/<pkg>/vlaskills.stamp records both).
# - The ros-* wheels' exported *__rosidl_generator_pyExport.cmake files name the wheel
#   build machine's Python and numpy include dirs; they are rewritten to this venv's
#   (again after any reinstall of the wheels: the stamp changes then).
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="$(cd "${1:-$ROOT/.venv}" && pwd)"
PY="$VENV/bin/python"
BUILD="$ROOT/build/interfaces"
JOBS="${JOBS:-$(nproc)}"

if ! "$PY" -c "import rclpy" 2>/dev/null; then
    echo "build_interfaces: rclpy is not installed in $VENV; skipping (pip install -e '.[ros]')"
    exit 0
fi
for tool in cmake make cc c++; do
    command -v "$tool" >/dev/null || { echo "build_interfaces: '$tool' not found" >&2; exit 2; }
done

export AMENT_PREFIX_PATH="$VENV${AMENT_PREFIX_PATH:+:$AMENT_PREFIX_PATH}"
export CMAKE_PREFIX_PATH="$VENV${CMAKE_PREFIX_PATH:+:$CMAKE_PREFIX_PATH}"

py_include="$("$PY" -c 'import sysconfig; print(sysconfig.get_paths()["include"])')"
np_include="$("$PY" -c 'import numpy; print(numpy.get_include())')"
wheels="$("$PY" -m pip list --format=freeze 2>/dev/null | grep -i '^ros-' | sort | sha256sum | cut -c1-16)"

patch_exports() {
    local file changed=0
    while IFS= read -r -d '' file; do
        if grep -q '/opt/python/' "$file"; then
            sed -i -E \
                -e "s#/opt/python/[^;\"]*/include/python3\.[0-9]+#${py_include}#g" \
                -e "s#/opt/python/[^;\"]*/numpy/_core/include#${np_include}#g" \
                -e "s#/opt/python/[^;\"]*/numpy/core/include#${np_include}#g" "$file"
            changed=$((changed + 1))
        fi
    done < <(find "$VENV/share" -name '*__rosidl_generator_pyExport.cmake' -print0)
    [ "$changed" -eq 0 ] || echo "build_interfaces: patched $changed pyExport.cmake file(s)"
}

stamp_of() {  # the sources of package $1 + the ros wheels
    # (COLCON_IGNORE only tells colcon to leave the bundled copies to packaging/ros/vlaskills)
    (cd "$ROOT/interfaces/$1" && find . -type f ! -name COLCON_IGNORE | sort | xargs sha256sum; echo "$wheels") \
        | sha256sum | cut -c1-16
}

build_package() {  # $1: package name
    local pkg="$1" stamp_file="$VENV/share/$1/vlaskills.stamp" stamp start
    stamp="$(stamp_of "$pkg")"
    if [ -f "$stamp_file" ] && [ "$(cat "$stamp_file")" = "$stamp" ] \
        && "$PY" -c "import $pkg.msg" 2>/dev/null; then
        echo "build_interfaces: $pkg is up to date"
        return
    fi
    start=$SECONDS
    echo "build_interfaces: building $pkg into $VENV"
    cmake -S "$ROOT/interfaces/$pkg" -B "$BUILD/$pkg" -Wno-dev \
        -DCMAKE_BUILD_TYPE=Release \
        -DCMAKE_PREFIX_PATH="$VENV" -DCMAKE_INSTALL_PREFIX="$VENV" \
        -DPython3_EXECUTABLE="$PY" -DPYTHON_EXECUTABLE="$PY" \
        -DBUILD_TESTING=OFF >"$BUILD/$pkg.log" 2>&1 \
        || { tail -40 "$BUILD/$pkg.log" >&2; exit 1; }
    cmake --build "$BUILD/$pkg" -j "$JOBS" >>"$BUILD/$pkg.log" 2>&1 \
        || { tail -40 "$BUILD/$pkg.log" >&2; exit 1; }
    cmake --install "$BUILD/$pkg" >>"$BUILD/$pkg.log" 2>&1 \
        || { tail -40 "$BUILD/$pkg.log" >&2; exit 1; }
    "$PY" -c "import $pkg.msg" || { echo "build_interfaces: $pkg built but does not import" >&2; exit 1; }
    echo "$stamp" >"$stamp_file"
    echo "build_interfaces: $pkg built in $((SECONDS - start)) s"
}

needs_build() {  # $1: a package built only when it is not provided by a ROS install
    [ -f "$VENV/share/$1/vlaskills.stamp" ] || ! "$PY" -c "import $1.msg" 2>/dev/null
}

mkdir -p "$BUILD"
touch "$BUILD/COLCON_IGNORE"  # a colcon workspace holding this checkout skips these build trees
patch_exports
for pkg in vision_msgs tf2_msgs; do
    if needs_build "$pkg"; then
        build_package "$pkg"
    else
        echo "build_interfaces: $pkg is provided by the environment; not building it"
    fi
done
build_package vlaskills_interfaces
