#!/usr/bin/env bash
# Inside the run's private namespaces (tests/gui/run.sh): mount what the checks see, then hand over
# to tests/gui/runner.py inside the root. Never run it directly: its mounts would be the machine's.
set -euo pipefail
root=$1 checkout=$2 shared=$3
[ "$$" = 1 ] || { echo "make test-gui: namespace.sh runs only as the first process of a new PID namespace" >&2; exit 1; }

inside=/mnt/crowd-cache  # the checkout and ../shared side by side, as outside
mkdir -p "$root$inside/checkout" "$root$inside/shared"
mount -t proc proc "$root/proc"
mount -t tmpfs -o mode=1777 tmpfs "$root/tmp"          # private /tmp: X sockets, profiles
mount -t tmpfs -o mode=1777 tmpfs "$root/dev/shm"
mount --bind -o ro "$checkout" "$root$inside/checkout"  # read-only but for out/gui
mount --bind "$checkout/out/gui" "$root$inside/checkout/out/gui"
if [ -d "$shared" ]; then mount --bind -o ro "$shared" "$root$inside/shared"; fi

exec chroot "$root" env -i PATH=/usr/bin:/bin HOME=/tmp LANG=C.UTF-8 PYTHONDONTWRITEBYTECODE=1 \
  GUI_CHECKS="${GUI_CHECKS:-}" python3 "$inside/checkout/tests/gui/runner.py"
