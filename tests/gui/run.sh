#!/usr/bin/env bash
# make test-gui: every tests/gui/check_*.py in a real Blender 4.3.2 window on a virtual screen.
#
#   [GUI_ROOT=/path/to/root] [GUI_CHECKS=name,name] tests/gui/run.sh
#
# The Debian root (tests/gui/setup_root.sh) is .gui/trixie of this checkout unless GUI_ROOT names
# another one, for example another checkout's: runs from several checkouts share it, each in its
# own namespaces (mounts, processes, /tmp, X display, Blender profile) and writing into its own
# out/gui/. A lock on the root's parent folder keeps a set-up from running while a run uses it.
set -euo pipefail

checkout=$(cd "$(dirname "$0")/../.." && pwd)
root=$(realpath -m "${GUI_ROOT:-$checkout/.gui/trixie}")
shared=$(realpath -m "$checkout/../shared")
out="$checkout/out/gui"

fail() { echo "make test-gui: $*" >&2; exit 1; }
[ "$(id -u)" = 0 ] || fail "the GUI checks need root rights (a Debian root folder, chroot, mount namespaces); run them as root"

mkdir -p "$(dirname "$root")"
exec 9<"$(dirname "$root")"
flock -x 9
bash "$checkout/tests/gui/setup_root.sh" "$root"
flock -s 9  # set-up done: other runs may use the root beside this one, a rebuild waits

rm -rf "$out"
mkdir -p "$out"
"$checkout/.venv/bin/python" "$checkout/tools/build_extension.py" --output-dir "$out/dist" >"$out/build.log" 2>&1 \
  || fail "building the extension zip failed (see $out/build.log)"

# One private mount and PID namespace for the whole run: its mounts (the checkout, ../shared,
# /proc, /tmp) are invisible outside and vanish with it, and when its first process ends, or this
# script is killed (--kill-child), every process inside ends too, Xvfb and Blender included.
exec unshare --mount --pid --fork --kill-child --propagation private \
  bash "$checkout/tests/gui/namespace.sh" "$root" "$checkout" "$shared"
