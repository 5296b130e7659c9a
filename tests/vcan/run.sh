#!/usr/bin/env bash
# Runs the SocketCAN tests (tests/it/hil_vcan.rs, `#[ignore]`d on the host) against a real
# `vcan0` inside a small VM, for hosts whose kernel has no CAN (AF_CAN fails with errno 97):
#
#   1. takes the binaries `cargo test --workspace` built (the `it` test binary, precess,
#      hil-sim: nothing new is compiled after it) and the shared libraries they load (ldd);
#   2. fetches Debian's kernel (the package linux-image-amd64 depends on) with
#      `apt-get download`, unpacks only the kernel image and the CAN modules, extracts the
#      uncompressed vmlinux from the xz payload of vmlinuz (python lzma) for a fast PVH
#      direct boot; cached under $CARGO_TARGET_DIR/vcan-cache (default target/vcan-cache),
#      never in git;
#   3. builds a busybox initramfs that loads can, can-raw, can-dev, vcan (in that order),
#      creates vcan0 and runs the test binary, printing its result lines and
#      `VCAN-TEST-EXIT=<status>` on the console. The test binary runs its `hil_vcan::` tests
#      with `--ignored`. The
#      fault matrix runs the real `precess` and `hil-sim` binaries (stripped) against vcan0:
#      they go into the initramfs at the paths the test binary knows
#      (`CARGO_BIN_EXE_precess`, `HIL_SIM_BIN`), with their libraries at the same paths and
#      the configs the tests name, under the same repository path;
#   4. boots it with qemu (KVM only if /proc/cpuinfo shows vmx or svm, else TCG), prints the
#      `cargo test` result lines, and exits with the test binary's status (1 if none).
#
# Needs root for apt-get (qemu-system-x86, busybox-static, cpio) when missing.
set -euo pipefail
cd "$(dirname "$0")/../.."
ROOT=$PWD
TARGET_DIR=${CARGO_TARGET_DIR:-$ROOT/target}
CACHE=$TARGET_DIR/vcan-cache
mkdir -p "$CACHE"
log() { echo "vcan: $*" >&2; }

# --- 1. tools -------------------------------------------------------------------------
missing=()
command -v qemu-system-x86_64 >/dev/null || missing+=(qemu-system-x86)
[ -x /bin/busybox ] && file -L /bin/busybox 2>/dev/null | grep -q static || missing+=(busybox-static)
command -v cpio >/dev/null || missing+=(cpio)
command -v file >/dev/null || missing+=(file)
if [ ${#missing[@]} -gt 0 ]; then
    log "installing ${missing[*]}"
    apt-get install -y --no-install-recommends "${missing[@]}" >&2 \
        || { apt-get update >&2 && apt-get install -y --no-install-recommends "${missing[@]}" >&2; }
fi

# --- 2. the test binary ----------------------------------------------------------------
executable() { # reads cargo's JSON messages, prints the last test executable
    python3 -c '
import json, sys
exe = None
for line in sys.stdin:
    try:
        m = json.loads(line)
    except ValueError:
        continue
    if m.get("reason") == "compiler-artifact" and m.get("executable") and m["target"]["name"] == "it":
        exe = m["executable"]
    elif m.get("reason") == "compiler-message" and m["message"].get("level") == "error":
        sys.stderr.write(m["message"].get("rendered") or m["message"].get("message", "") + "\n")
if not exe:
    sys.exit(1)
print(exe)'
}
# The binaries `cargo test --workspace` builds (nothing new to compile after it): the
# test binary, the precess binary its tests run and hil-sim, each with the shared
# libraries it loads, copied into the initramfs at the same paths.
BIN=$(cargo test --test it --no-run --message-format=json 2>"$CACHE/build.err" | executable) || {
    log "building tests/it failed (cargo's log: $CACHE/build.err)"
    exit 1
}
PRECESS_EXE=$TARGET_DIR/debug/precess
HIL_SIM_EXE=$TARGET_DIR/debug/hil-sim
for exe in "$BIN" "$PRECESS_EXE" "$HIL_SIM_EXE"; do
    [ -x "$exe" ] || { log "$exe was not built"; exit 1; }
done
log "test binary: $BIN (with $PRECESS_EXE, $HIL_SIM_EXE)"

# --- 3. kernel --------------------------------------------------------------------------
kernel_pkg() { apt-cache depends linux-image-amd64 2>/dev/null | awk '/Depends: linux-image-/ {print $2; exit}'; }
PKG=$(kernel_pkg)
if [ -z "$PKG" ]; then
    log "apt-cache knows no linux-image-amd64: apt-get update"
    apt-get update >&2
    PKG=$(kernel_pkg)
fi
[ -n "$PKG" ] || { log "apt-cache still knows no linux-image-amd64"; exit 1; }
KVER=${PKG#linux-image-}
KROOT=$CACHE/$PKG
if [ ! -f "$KROOT/vmlinux" ]; then
    log "fetching $PKG"
    (cd "$CACHE" && ls "${PKG}"_*.deb >/dev/null 2>&1 || apt-get download "$PKG" >&2)
    rm -rf "$KROOT.tmp" && mkdir -p "$KROOT.tmp"
    # Only the kernel image and the CAN modules: the whole package unpacks to ~400 MB,
    # which a nearly full CI disk may not have.
    dpkg-deb --fsys-tarfile "$(ls "$CACHE/${PKG}"_*.deb | head -1)" |
        tar -x -C "$KROOT.tmp" --wildcards "./boot/vmlinuz-$KVER" \
            "./lib/modules/$KVER/kernel/net/can/*" "./lib/modules/$KVER/kernel/drivers/net/can/*"
    python3 - "$KROOT.tmp/boot/vmlinuz-$KVER" "$KROOT.tmp/vmlinux" <<'PY'
import lzma, sys
data = open(sys.argv[1], "rb").read()
start = data.find(b"\xfd7zXZ\x00")
if start < 0:
    sys.exit("no xz payload in " + sys.argv[1])
d = lzma.LZMADecompressor(format=lzma.FORMAT_XZ)
out = d.decompress(data[start:])
if not out.startswith(b"\x7fELF"):
    sys.exit("the xz payload is not an ELF kernel")
open(sys.argv[2], "wb").write(out)
PY
    rm -f "$KROOT.tmp/boot/vmlinuz-$KVER" "$CACHE/${PKG}"_*.deb
    mv "$KROOT.tmp" "$KROOT"
fi

# --- 4. initramfs -----------------------------------------------------------------------
INITRD=$CACHE/initramfs
rm -rf "$INITRD" && mkdir -p "$INITRD"/{bin,dev,proc,sys,tmp,lib/modules}
cp /bin/busybox "$INITRD/bin/busybox"
for a in sh mount insmod ip poweroff sleep cat echo; do ln -s busybox "$INITRD/bin/$a"; done
MODS=$KROOT/lib/modules/$KVER/kernel
for m in net/can/can net/can/can-raw drivers/net/can/dev/can-dev drivers/net/can/vcan; do
    name=$(basename "$m")
    if [ -f "$MODS/$m.ko" ]; then
        cp "$MODS/$m.ko" "$INITRD/lib/modules/$name.ko"
    elif [ -f "$MODS/$m.ko.xz" ]; then
        python3 -c 'import lzma,sys; open(sys.argv[2],"wb").write(lzma.open(sys.argv[1]).read())' \
            "$MODS/$m.ko.xz" "$INITRD/lib/modules/$name.ko"
    else
        log "module $m not found in $PKG"
        exit 1
    fi
done
# Stripped: the debug info would not fit the VM's memory.
strip -o "$INITRD/it" "$BIN"
strip -o "$INITRD/hil-sim" "$HIL_SIM_EXE"
mkdir -p "$INITRD$(dirname "$PRECESS_EXE")" "$INITRD$ROOT/config" "$INITRD$ROOT/tests/fixtures/hil" \
    "$INITRD$ROOT/target/tmp"
strip -o "$INITRD$PRECESS_EXE" "$PRECESS_EXE"
# The dynamic loader and libraries (glibc, libgcc_s) the three binaries load.
libs() { ldd "$1" | awk '$2 == "=>" && $3 ~ /^\// {print $3} $1 ~ /^\// {print $1}'; }
for lib in $({ libs "$BIN"; libs "$PRECESS_EXE"; libs "$HIL_SIM_EXE"; } | sort -u); do
    mkdir -p "$INITRD$(dirname "$lib")"
    cp -L "$lib" "$INITRD$lib"
done
cp config/*.toml "$INITRD$ROOT/config/"
cp tests/fixtures/hil/*.toml "$INITRD$ROOT/tests/fixtures/hil/"
cat > "$INITRD/init" <<'INIT'
#!/bin/sh
mount -t proc proc /proc
mount -t sysfs sys /sys
mount -t devtmpfs dev /dev
for m in can can-raw can-dev vcan; do
    insmod /lib/modules/$m.ko || echo "VCAN: insmod $m failed"
done
ip link add dev vcan0 type vcan && ip link set up vcan0 || echo "VCAN: no vcan0"
cd /tmp
export HIL_SIM_BIN=/hil-sim
/it --ignored --test-threads=1 --nocapture hil_vcan::
echo "VCAN-TEST-EXIT=$?"
poweroff -f
INIT
chmod +x "$INITRD/init"
(cd "$INITRD" && find . | cpio -o -H newc --quiet | gzip -1) > "$CACHE/initramfs.cpio.gz"

# --- 5. boot ----------------------------------------------------------------------------
ACCEL=(-accel tcg)
if grep -qE 'vmx|svm' /proc/cpuinfo && [ -w /dev/kvm ]; then ACCEL=(-enable-kvm -cpu host); fi
log "booting $PKG (${ACCEL[*]})"
CONSOLE=$CACHE/console.log
timeout 900 qemu-system-x86_64 "${ACCEL[@]}" -m 1024 -smp 2 -nographic -no-reboot -nic none \
    -kernel "$KROOT/vmlinux" -initrd "$CACHE/initramfs.cpio.gz" \
    -append 'console=ttyS0 quiet panic=-1' </dev/null >"$CONSOLE" 2>&1 || true

# --- 6. result --------------------------------------------------------------------------
tr -d '\r' <"$CONSOLE" | grep -aE '^(running [0-9]+ test|test |test result:|VCAN|.* attempt [0-9]+:)' || true
status=$(tr -d '\r' <"$CONSOLE" | grep -ao 'VCAN-TEST-EXIT=[0-9]*' | tail -1 | cut -d= -f2)
if [ -z "$status" ]; then
    log "no exit status on the console; last lines:"
    tail -30 "$CONSOLE" >&2
    exit 1
fi
log "test binary exit status $status"
exit "$status"
