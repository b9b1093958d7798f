#!/usr/bin/env bash
# Build the small Linux VM in which the SocketCAN tests run (tests/vm/, marker `vm`).
#
#   bash scripts/vm/build.sh [--install]      # --install: apt-get the Debian packages first
#
# Output in ${HFCOSIM_VM_DIR:-$HOME/.cache/hfcosim/vm}: vmlinuz (Debian's kernel, unpacked from
# its package with dpkg-deb, not installed: no boot hooks) and initrd.img (a busybox initramfs
# that loads the CAN, vcan, virtio and 9p modules, mounts the host's root read-only over 9p,
# creates vcan0 and runs one command; no network).  Needs qemu-system-x86, busybox-static,
# can-utils (for the tests), cpio, gzip; with --install they are installed with apt-get.
set -euo pipefail

if [ "${1:-}" = "--install" ]; then
    if command -v apt-get >/dev/null 2>&1; then
        SUDO=""; [ "$(id -u)" = 0 ] || SUDO="sudo"
        $SUDO apt-get update -qq
        $SUDO apt-get install -y -qq qemu-system-x86 busybox-static can-utils cpio >/dev/null
    else
        echo "vm: no apt-get: install qemu-system-x86, busybox-static, can-utils and cpio by hand" >&2
        exit 2
    fi
fi

OUT="${HFCOSIM_VM_DIR:-$HOME/.cache/hfcosim/vm}"
mkdir -p "$OUT"
if [ -s "$OUT/vmlinuz" ] && [ -s "$OUT/initrd.img" ] && [ "${HFCOSIM_VM_REBUILD:-0}" = 0 ]; then
    echo "vm: $OUT is built (HFCOSIM_VM_REBUILD=1 rebuilds)" >&2
    exit 0
fi
for tool in busybox gzip apt-get dpkg-deb; do
    command -v "$tool" >/dev/null 2>&1 || { echo "vm: missing $tool" >&2; exit 2; }
done
BUSYBOX="$(command -v busybox)"
# the initramfs needs a static busybox (busybox-static)
if ! file -L "$BUSYBOX" 2>/dev/null | grep -q "statically linked"; then
    [ -x /bin/busybox ] && BUSYBOX=/bin/busybox
fi

WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
cd "$WORK"
# linux-image-amd64 is a meta package: its dependency is the versioned kernel package
apt-get download linux-image-amd64 >/dev/null 2>&1
META="$(ls linux-image-amd64_*.deb)"
KPKG="$(dpkg-deb -f "$META" Depends | sed -e 's/ (.*//' -e 's/,.*//')"
apt-get download "$KPKG" >/dev/null 2>&1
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
mount -t 9p -o trans=virtio,version=9p2000.L,ro,msize=262144 hostroot /host || echo "vm: no host root"
mount -t proc proc /host/proc
mount -t sysfs sys /host/sys
mount -t devtmpfs dev /host/dev
mount -t tmpfs tmp /host/tmp
mkdir -p /host/tmp/vm
mount -t 9p -o trans=virtio,version=9p2000.L,msize=262144 out /host/tmp/vm || echo "vm: no out share"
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
(cd initramfs && find . | $CPIO -o -H newc 2>/dev/null | gzip -1) > "$OUT/initrd.img"
cp "kernel/boot/vmlinuz-$KVER" "$OUT/vmlinuz"
echo "$KVER" > "$OUT/kernel-version"
echo "vm: built $OUT (kernel $KVER)" >&2
