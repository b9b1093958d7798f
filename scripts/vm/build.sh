#!/usr/bin/env bash
# Build the small Linux VM in which the SocketCAN tests run (tests/test_socketcan_vm.py,
# marker `socketcan_vm`).
#
#   bash scripts/vm/build.sh [--install]   # --install: first apt-get what is missing
#
# Output in ${HFCOSIM_VM_DIR:-$HOME/.cache/hfcosim/vm}: vmlinuz (Debian's kernel, unpacked from
# its package with dpkg-deb, not installed: no boot hooks) and initrd.img (a busybox initramfs
# that loads the CAN, vcan, virtio and 9p modules, mounts the host's root read-only over 9p
# with the guest's page cache on (cache=loose: Python imports are several times faster; the
# tests do not change the files they read), creates vcan0, prints "vm: ready", runs one
# command and powers off; no network).  The image is keyed by the kernel package version apt
# would download, busybox's version and this script (file `key`): a second call with the
# same key builds nothing.  Needs qemu-system-x86, busybox-static, can-utils (for the tests),
# gzip (cpio: busybox's when missing); --install installs the missing ones with apt-get (as root or with sudo -n).
# Exit status 2 with a one-line reason when something cannot be had.
set -euo pipefail

NEED="qemu-system-x86 busybox-static can-utils"
if [ "${1:-}" = "--install" ]; then
    # only what is missing; apt-get update only when something is
    missing=""
    for pkg in $NEED; do
        dpkg-query -W -f='${Status}' "$pkg" 2>/dev/null | grep -q "install ok installed" || missing="$missing $pkg"
    done
    if [ -n "$missing" ]; then
        SUDO=""
        if [ "$(id -u)" != 0 ]; then
            if sudo -n true 2>/dev/null; then SUDO="sudo -n"; else
                echo "vm: not root and no sudo: install$missing by hand (apt-get install$missing)" >&2; exit 2
            fi
        fi
        if ! command -v apt-get >/dev/null 2>&1; then
            echo "vm: no apt-get: install$missing (Debian package names) by hand" >&2; exit 2
        fi
        echo "vm: installing$missing" >&2
        $SUDO timeout 600 apt-get update -qq \
            && $SUDO env DEBIAN_FRONTEND=noninteractive timeout 900 apt-get install -y -qq --no-install-recommends \
                $missing >/dev/null \
            || { echo "vm: apt-get install$missing failed" >&2; exit 2; }
    fi
fi

OUT="${HFCOSIM_VM_DIR:-$HOME/.cache/hfcosim/vm}"
mkdir -p "$OUT"
for tool in busybox gzip apt-get apt-cache dpkg-deb; do
    command -v "$tool" >/dev/null 2>&1 || {
        if [ -s "$OUT/vmlinuz" ] && [ -s "$OUT/initrd.img" ]; then
            echo "vm: no $tool to check the image in $OUT against the packages: using it as it is" >&2; exit 0
        fi
        echo "vm: missing $tool (Debian: apt-get install busybox-static; apt-get, apt-cache and dpkg-deb are Debian's)" >&2
        exit 2
    }
done
BUSYBOX="$(command -v busybox)"
# the initramfs needs a static busybox (Debian: busybox-static; ldd fails on a static binary)
if ldd "$BUSYBOX" >/dev/null 2>&1; then
    [ -x /bin/busybox ] && ! ldd /bin/busybox >/dev/null 2>&1 && BUSYBOX=/bin/busybox
fi
if ldd "$BUSYBOX" >/dev/null 2>&1; then
    echo "vm: $BUSYBOX is linked dynamically: the initramfs needs busybox-static" >&2; exit 2
fi

# the image is keyed by the kernel package apt would download, busybox and this script
KCAND="$(apt-cache policy linux-image-amd64 2>/dev/null | sed -n 's/^ *Candidate: *//p')"
if [ -z "$KCAND" ] || [ "$KCAND" = "(none)" ]; then
    if [ -s "$OUT/vmlinuz" ] && [ -s "$OUT/initrd.img" ]; then
        echo "vm: apt knows no kernel package linux-image-amd64: using the image in $OUT as it is" >&2; exit 0
    fi
    echo "vm: no kernel package: apt knows no linux-image-amd64 (apt-get update?)" >&2; exit 2
fi
KEY="linux-image-amd64 $KCAND; busybox $("$BUSYBOX" 2>&1 | head -1 | cut -d' ' -f2); build.sh $(sha256sum "$0" | cut -c1-16)"
if [ -s "$OUT/vmlinuz" ] && [ -s "$OUT/initrd.img" ] && [ "$(cat "$OUT/key" 2>/dev/null)" = "$KEY" ] \
        && [ "${HFCOSIM_VM_REBUILD:-0}" = 0 ]; then
    echo "vm: $OUT is built for $KEY (HFCOSIM_VM_REBUILD=1 rebuilds)" >&2
    exit 0
fi

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
# linux-image-amd64 is a meta package: its dependency is the versioned kernel package
apt-get download linux-image-amd64 >/dev/null 2>&1 || {
    echo "vm: no kernel package: apt-get download linux-image-amd64 failed (network?)" >&2; exit 2; }
META="$(ls linux-image-amd64_*.deb)"
KPKG="$(dpkg-deb -f "$META" Depends | sed -e 's/ (.*//' -e 's/,.*//')"
apt-get download "$KPKG" >/dev/null 2>&1 || {
    echo "vm: no kernel package: apt-get download $KPKG failed (network?)" >&2; exit 2; }
dpkg-deb -x "$(ls "${KPKG}"_*.deb)" kernel
KVER="$(ls kernel/lib/modules)"
MODS="kernel/lib/modules/$KVER/kernel"

mkdir -p initramfs/bin initramfs/modules initramfs/proc initramfs/sys initramfs/dev initramfs/host
cp "$BUSYBOX" initramfs/bin/busybox
# the modules and their dependencies (the "depends=" field of each .ko), dependencies first
WANT="virtio_pci 9pnet_virtio 9p can can-raw vcan"
: > initramfs/modules/order
find_ko() { find "$MODS" \( -name "$1.ko" -o -name "$1.ko.xz" -o -name "$1.ko.zst" \) | head -1; }
add_module() {
    local m="$1" f deps d
    grep -qx "$m" initramfs/modules/order && return 0
    f="$(find_ko "$m")"
    [ -n "$f" ] || { echo "vm: no module $m in $KPKG" >&2; return 1; }
    case "$f" in
        *.xz) xz -dc "$f" > "initramfs/modules/$m.ko" ;;
        *.zst) zstd -qdc "$f" > "initramfs/modules/$m.ko" ;;
        *) cp "$f" "initramfs/modules/$m.ko" ;;
    esac
    deps="$(grep -a -o 'depends=[A-Za-z0-9_,-]*' "initramfs/modules/$m.ko" | head -1 | cut -d= -f2 | tr ',' ' ')"
    for d in $deps; do add_module "$d"; done
    grep -qx "$m" initramfs/modules/order || echo "$m" >> initramfs/modules/order
}
for m in $WANT; do add_module "$m"; done
cat > initramfs/init <<'INIT'
#!/bin/busybox sh
/bin/busybox --install -s /bin
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
for m in $(cat /modules/order); do insmod /modules/$m.ko 2>/dev/null || echo "vm: insmod $m failed"; done
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144,cache=loose hostroot /host || echo "vm: no host root"
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
mkdir -p /hosttmp && mount -o bind /host/tmp /hosttmp   # the host's /tmp, before a tmpfs covers it
mount -t tmpfs tmp /host/tmp
mkdir -p /host/tmp/vm
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 out /host/tmp/vm || echo "vm: no out share"
# folders of the host's /tmp the run needs (a checkout there), read-only at their own paths
for p in $(cat /host/tmp/vm/binds 2>/dev/null); do
    mkdir -p "/host$p" && mount -o bind "/hosttmp${p#/tmp}" "/host$p" || echo "vm: cannot show $p"
done
ip link add dev vcan0 type vcan && ip link set vcan0 mtu 72 && ip link set up vcan0
ip link set up lo
echo "vm: ready $(cut -d' ' -f1 /proc/uptime) s"
chroot /host /bin/sh /tmp/vm/run.sh > /host/tmp/vm/output.txt 2>&1
echo $? > /host/tmp/vm/rc
sync
poweroff -f
INIT
chmod +x initramfs/init
CPIO="cpio"; command -v cpio >/dev/null 2>&1 || CPIO="$BUSYBOX cpio"
(cd initramfs && find . | $CPIO -o -H newc 2>/dev/null | gzip -1) > "$OUT/initrd.img.new"
# into place whole: a session that reads the folder meanwhile sees the old image or the new one
cp "kernel/boot/vmlinuz-$KVER" "$OUT/vmlinuz.new"
mv "$OUT/initrd.img.new" "$OUT/initrd.img"
mv "$OUT/vmlinuz.new" "$OUT/vmlinuz"
echo "$KVER" > "$OUT/kernel-version"
echo "$KEY" > "$OUT/key"
echo "vm: built $OUT for $KEY (kernel $KVER)" >&2
