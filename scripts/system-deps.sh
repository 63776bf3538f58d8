#!/usr/bin/env bash
# System packages the project needs, installed with apt-get when missing.
#   ./scripts/system-deps.sh            the tests' packages:
#     - libclang-dev: bindgen (build script of fmi-sys, used by the rust-fmi importer
#       in conformance/rust-importer) loads libclang.so at build time.
#     - libtbb12: the Ecos co-simulation engine (PyPI ecospy, tests/test_ssp_engines.py)
#       links libtbb.so.12.
#     - valgrind: callgrind counts the instructions of python -m rip.instruction_bench
#       (tests/test_instruction_bench.py).
#   ./scripts/system-deps.sh PKG...     those packages (python-env.sh asks for python3-venv).
# Idempotent: does nothing when every package is already installed. Runs apt-get
# directly as root, through sudo otherwise. When another apt or dpkg process holds the
# package manager's lock (unattended-upgrades on a fresh machine, a second script), it
# waits for it (up to APT_LOCK_WAIT seconds, default 600) instead of failing. On systems
# without apt-get (macOS, ...) it only checks and tells what is missing.
set -euo pipefail

if [ "$#" -gt 0 ]; then
    packages=("$@")
else
    packages=(libclang-dev libtbb12 valgrind)
fi
lock_wait="${APT_LOCK_WAIT:-600}"

missing=()
for p in "${packages[@]}"; do
    if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q '^install ok installed$'; then
        missing+=("$p")
    fi
done
[ "${#missing[@]}" -eq 0 ] && exit 0

if ! command -v apt-get >/dev/null 2>&1; then
    echo "system-deps: missing ${missing[*]} and no apt-get here: install them with the system's" \
         "package manager (for libclang-dev: libclang, or set LIBCLANG_PATH to the directory" \
         "holding libclang.so)" >&2
    exit 1
fi

if [ "$(id -u)" -eq 0 ]; then
    sudo=()
elif command -v sudo >/dev/null 2>&1; then
    sudo=(sudo)
else
    echo "system-deps: need root or sudo to install ${missing[*]}" >&2
    exit 1
fi

# The locks apt and dpkg take (fcntl locks on these files).
lock_files=(/var/lib/dpkg/lock-frontend /var/lib/dpkg/lock /var/lib/apt/lists/lock /var/cache/apt/archives/lock)

locks_held() {
    command -v fuser >/dev/null 2>&1 || return 1
    local existing=()
    for f in "${lock_files[@]}"; do [ -e "$f" ] && existing+=("$f"); done
    [ "${#existing[@]}" -gt 0 ] && "${sudo[@]}" fuser "${existing[@]}" >/dev/null 2>&1
}

# apt-get with its own lock timeout; if it still fails on a lock (older apt, or the lists
# lock during update), wait and try again until lock_wait seconds have passed.
apt_get() {
    local started=$SECONDS err
    err="$(mktemp)"
    while true; do
        if locks_held; then
            echo "system-deps: another apt/dpkg process holds the package manager's lock; waiting" \
                 "(up to ${lock_wait} s)" >&2
            while locks_held && [ $((SECONDS - started)) -lt "$lock_wait" ]; do sleep 5; done
        fi
        if "${sudo[@]}" env DEBIAN_FRONTEND=noninteractive \
            apt-get -o DPkg::Lock::Timeout="$lock_wait" "$@" 2>"$err"; then
            rm -f "$err"
            return 0
        fi
        if grep -qiE 'could not get lock|unable to acquire|is another process using it' "$err" \
            && [ $((SECONDS - started)) -lt "$lock_wait" ]; then
            echo "system-deps: apt-get $1 found the lock taken; retrying" >&2
            sleep 5
            continue
        fi
        cat "$err" >&2
        rm -f "$err"
        return 1
    done
}

echo "system-deps: installing ${missing[*]} with apt-get" >&2
apt_get update -qq
apt_get install -y -qq --no-install-recommends "${missing[@]}" >/dev/null
