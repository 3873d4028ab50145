#!/bin/sh
# PID 1 of the User-Mode Linux guest that gives the test suite real SocketCAN (vcan).
# The guest's root is the host's filesystem, read-only; the work tree is mounted writable.
# Environment (from the kernel command line): SG_WORKDIR, SG_JOB (a shell script to run there),
# SG_PYTHON (an interpreter used to power off).  The job's exit status becomes UML's exit status.
export PATH=/usr/local/sbin:/usr/local/bin:/usr/sbin:/usr/bin:/sbin:/bin
export HOME=/tmp LANG=C.UTF-8

fail() { echo "uml-init: $*" >&2; echo 125 > /proc/exitcode; poweroff_now; }
poweroff_now() {
    sync
    for python in "$SG_PYTHON" /usr/bin/python3; do
        [ -x "$python" ] && "$python" -c 'import ctypes; ctypes.CDLL(None).reboot(0x4321FEDC)'
    done
    exit 1
}

mount -t proc proc /proc
mount -t sysfs sysfs /sys
mount -t devtmpfs devtmpfs /dev 2>/dev/null || mount -t tmpfs tmpfs /dev
# Without devtmpfs the basic nodes must be made by hand.
[ -c /dev/null ] || mknod -m 666 /dev/null c 1 3
[ -c /dev/zero ] || mknod -m 666 /dev/zero c 1 5
[ -c /dev/random ] || mknod -m 666 /dev/random c 1 8
[ -c /dev/urandom ] || mknod -m 666 /dev/urandom c 1 9
[ -c /dev/tty ] || mknod -m 666 /dev/tty c 5 0
[ -e /dev/fd ] || ln -s /proc/self/fd /dev/fd
mkdir -p /dev/shm /dev/pts && mount -t tmpfs tmpfs /dev/shm
mount -t tmpfs tmpfs /tmp
mount -t tmpfs tmpfs /run
# The work tree may itself live under /tmp or /run (CI clones anywhere): its mount point is made
# after those tmpfs mounts, inside them if need be.
mkdir -p "$SG_WORKDIR" 2>/dev/null
mount -t hostfs -o "$SG_WORKDIR" hostfs "$SG_WORKDIR" || fail "cannot mount $SG_WORKDIR writable"

ip link set lo up
# Syscalls cost ~40x more in UML than natively, so a Python CAN node falls behind a 2,000
# frame/s host sooner: give sockets room for a few seconds of backlog instead of dropping.
echo 8388608 > /proc/sys/net/core/rmem_max
echo 1048576 > /proc/sys/net/core/rmem_default
modules=/usr/lib/uml/modules/$(uname -r)/kernel
for m in net/can/can.ko net/can/can-raw.ko net/can/can-bcm.ko \
         drivers/net/can/dev/can-dev.ko drivers/net/can/vcan.ko; do
    insmod "$modules/$m" || fail "insmod $modules/$m failed"
done
for dev in vcan0 vcan1; do
    ip link add dev "$dev" type vcan || fail "cannot create $dev"
    ip link set "$dev" mtu 72 || fail "cannot enable CAN FD on $dev"
    ip link set up "$dev" || fail "cannot raise $dev"
done

cd "$SG_WORKDIR" || fail "no work dir"
sh "$SG_JOB"
echo $? > /proc/exitcode
poweroff_now
