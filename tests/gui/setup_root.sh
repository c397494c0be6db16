#!/usr/bin/env bash
# Set up (once) a Debian 13 "trixie" root folder with Blender 4.3.2 and what the GUI checks need,
# without changing anything outside that folder (docs/compatibility.md, "The real window").
#
#   tests/gui/setup_root.sh ROOT
#   tests/gui/setup_root.sh --complete ROOT     (exit status 0 when ROOT is complete, else 1)
#
# A root whose completion marker lists every package below is reused as it is. A root without
# the marker is half-built (an interrupted first run) and is deleted and built again; one whose
# marker lacks packages (a newer list) gets them installed in place. debootstrap itself is
# fetched as a .deb into ROOT's sibling folder "ROOT.tools" and run from there; every mount the
# build needs lives in a private mount namespace and vanishes with it, even when the build is
# killed. The caller holds the lock (tests/gui/run.sh).
set -euo pipefail

PACKAGES=(
  blender xvfb xauth imagemagick xdotool tesseract-ocr tesseract-ocr-eng
  python3-numpy libgl1-mesa-dri libegl-mesa0
)
BLENDER_VERSION=4.3.2
SUITE=trixie
MIRROR=${GUI_MIRROR:-http://deb.debian.org/debian}

fail() { echo "make test-gui: $*" >&2; exit 1; }

only_check=
if [ "${1:-}" = --complete ]; then only_check=1; shift; fi  # exit 0 if complete, else 1
[ $# -ge 1 ] || fail "usage: tests/gui/setup_root.sh [--complete] ROOT"
root=$(realpath -m "$1")
shift  # inside the namespace: the packages to install follow
marker="$root/.crowd-cache-gui-root"
tools="$root.tools"

mounted_inside() {  # mount points at or below $1 in this mount namespace
  awk -v r="$1" '$5 == r || index($5, r "/") == 1 { print $5 }' /proc/self/mountinfo
}

in_root() {  # a command inside the root, with a clean environment
  chroot "$root" env -i PATH=/usr/sbin:/usr/bin:/sbin:/bin HOME=/root LANG=C.UTF-8 \
    DEBIAN_FRONTEND=noninteractive "$@"
}

missing_packages() {
  local p
  for p in "${PACKAGES[@]}"; do grep -qx "package $p" "$marker" 2>/dev/null || echo "$p"; done
}

# The part that needs mounts: run in a private mount and PID namespace (see the end).
if [ "${CROWD_CACHE_SETUP_INSIDE:-}" = 1 ]; then
  if [ ! -e "$root/usr/bin/apt-get" ]; then
    DEBOOTSTRAP_DIR="$tools/debootstrap/usr/share/debootstrap" \
      "$tools/debootstrap/usr/sbin/debootstrap" --variant=minbase "$SUITE" "$root" "$MIRROR" \
      >"$tools/debootstrap.log" 2>&1 \
      || fail "debootstrap of $SUITE from $MIRROR failed (last line: $(tail -n 1 "$tools/debootstrap.log"))"
    # No documentation, manual pages or translations: a third less to unpack, nothing used.
    printf '%s\n' 'path-exclude=/usr/share/doc/*' 'path-exclude=/usr/share/man/*' \
      'path-exclude=/usr/share/locale/*' 'path-include=/usr/share/locale/locale.alias' \
      >"$root/etc/dpkg/dpkg.cfg.d/01-crowd-cache-nodoc"
    printf 'APT::Install-Recommends "false";\n' >"$root/etc/apt/apt.conf.d/01-crowd-cache"
    printf '#!/bin/sh\nexit 101\n' >"$root/usr/sbin/policy-rc.d"  # never start a service
    chmod +x "$root/usr/sbin/policy-rc.d"
  fi
  mountpoint -q "$root/proc" || mount -t proc proc "$root/proc"
  cp /etc/resolv.conf "$root/etc/resolv.conf"
  log="$tools/apt.log"
  {
    in_root dpkg --configure -a &&
      in_root apt-get --error-on=any update &&
      in_root apt-get install -y "$@" &&
      in_root apt-get clean
  } >"$log" 2>&1 || fail "installing ${*} in $root failed (see $log; last line: $(tail -n 1 "$log"))"
  exit 0
fi

[ "$(id -u)" = 0 ] || fail "setting up the Blender root needs root rights (debootstrap, chroot, mount); run it as root"
for tool in unshare chroot apt-get dpkg gpgv wget flock; do
  command -v "$tool" >/dev/null || fail "setting up the Blender root needs '$tool', which this machine lacks"
done

missing=$(missing_packages | tr '\n' ' ')
if [ -f "$marker" ] && [ -z "$missing" ]; then
  exit 0  # complete: reuse as it is
fi
[ -z "$only_check" ] || exit 1

if [ ! -f "$marker" ] && [ -e "$root" ]; then
  busy=$(mounted_inside "$root")
  [ -z "$busy" ] || fail "$root is half-built but has mounts inside ($(echo $busy)): unmount them first; nothing was deleted"
  echo "make test-gui: $root is half-built (no completion marker): deleting it and building again"
  rm -rf --one-file-system "$root"
fi

if [ ! -e "$root/usr/bin/apt-get" ]; then
  echo "make test-gui: building a Debian $SUITE root with Blender $BLENDER_VERSION in $root (once; a few minutes, about 1.3 GB)"
  rm -rf --one-file-system "$tools"
  mkdir -p "$tools/apt/lists/partial" "$tools/apt/cache/archives/partial" "$root"
  # debootstrap from trixie itself, through apt with private lists and cache: the machine's own
  # package lists and installed packages stay as they are.
  printf 'deb %s %s main\n' "$MIRROR" "$SUITE" >"$tools/apt/sources.list"
  apt_private=(-o "Dir::Etc::SourceList=$tools/apt/sources.list" -o Dir::Etc::SourceParts=/dev/null
    -o "Dir::State::Lists=$tools/apt/lists" -o "Dir::Cache=$tools/apt/cache" -o Debug::NoLocking=1)
  apt-get "${apt_private[@]}" --error-on=any update >"$tools/apt-host.log" 2>&1 \
    || fail "cannot reach Debian's packages at $MIRROR (apt-get update failed; see $tools/apt-host.log)"
  (cd "$tools" && apt-get "${apt_private[@]}" download debootstrap >>"$tools/apt-host.log" 2>&1) \
    || fail "cannot download debootstrap from $MIRROR (see $tools/apt-host.log)"
  dpkg -x "$tools"/debootstrap_*.deb "$tools/debootstrap"
  install_list=("${PACKAGES[@]}")
else
  echo "make test-gui: adding ${missing}to $root"
  install_list=($missing)
fi

# --kill-child and --pdeathsig: killing this script kills unshare, which kills the namespace's
# init, and with it every process and mount of the build.
CROWD_CACHE_SETUP_INSIDE=1 setpriv --pdeathsig KILL \
  unshare --mount --pid --fork --kill-child --propagation private \
  bash "$0" "$root" "${install_list[@]}" || exit 1

version=$(in_root dpkg-query -W -f '${Version}' blender 2>/dev/null || true)
case "$version" in
  "$BLENDER_VERSION"+*) ;;
  *) fail "$root has Blender '$version', the GUI checks are written for $BLENDER_VERSION" ;;
esac
{
  echo "blender $version"
  printf 'package %s\n' "${PACKAGES[@]}"
} >"$marker.new"
mv "$marker.new" "$marker"  # last: its presence means complete
echo "make test-gui: $root is ready (Blender $version)"
