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
for tool in unshare setpriv chroot flock realpath; do
  command -v "$tool" >/dev/null || fail "the GUI checks need '$tool' (util-linux, coreutils), which this machine lacks"
done

# Runs share the root under a shared lock; only a set-up (a first build, a rebuild of a half-built
# root, packages added) takes it alone, and waits for the runs using it to end.
mkdir -p "$(dirname "$root")"
exec 9<"$(dirname "$root")"
flock -s 9
if ! bash "$checkout/tests/gui/setup_root.sh" --complete "$root"; then
  flock -x 9
  setpriv --pdeathsig KILL bash "$checkout/tests/gui/setup_root.sh" "$root"
  flock -s 9
fi

rm -rf "$out"
mkdir -p "$out"
"$checkout/.venv/bin/python" "$checkout/tools/build_extension.py" --output-dir "$out/dist" --wheels >"$out/build.log" 2>&1 \
  || fail "building the extension zip failed (see $out/build.log)"

# One private mount and PID namespace for the whole run: its mounts (the checkout, ../shared,
# /proc, /tmp) are invisible outside and vanish with it, and when its first process ends, every
# process inside ends too, Xvfb and Blender included. That first process is killed when unshare
# dies (--kill-child); unshare blocks Ctrl-C and SIGTERM while it waits, so this script kills it
# on either, and --pdeathsig kills it if this script is killed outright (the Makefile starts this
# script the same way, so a kill -9 of make leaves nothing running either).
run=
trap 'kill -KILL $run 2>/dev/null; wait; echo "tests/gui: interrupted" >&2; exit 130' INT TERM HUP
setpriv --pdeathsig KILL unshare --mount --pid --fork --kill-child --propagation private \
  bash "$checkout/tests/gui/namespace.sh" "$root" "$checkout" "$shared" &
run=$!
wait "$run"
