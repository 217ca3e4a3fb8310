#!/usr/bin/env bash
# Checks the systemd files of this folder offline; CI runs it after `cargo build -p armd`.
#
#   systemd/verify.sh [BIN]     BIN: the directory holding the built binaries, or the
#                               armd binary itself (default: <workspace>/target/debug)
#
# `systemd-analyze verify` exits 0 even when it prints warnings (a misspelt directive, a
# bad value), so this script fails when it prints anything at all.
#
# The units name /usr/bin/armd, which does not exist on a build machine, and verify
# refuses a unit whose Exec*= binary is missing. So each unit is copied, under its own
# name, into a temporary directory with the Exec*= programs /usr/bin/NAME rewritten to
# BIN/NAME, the freshly built binaries, and the copies are verified. Everything else in
# the unit is verified as written. (A --root= tree does not work: systemd-analyze 252 then
# also wants sysinit.target and the rest of systemd's own units inside that tree.)
#
# User=armd need not exist: verify does not resolve users. armd.sysusers and armd.tmpfiles
# are checked too, in a throw-away root (sysusers creates armd there, tmpfiles then
# creates its paths owned by that user); the tmpfiles check needs root for its chown and
# is skipped otherwise.
#
# The udev rules (*.rules) are checked with `udevadm verify` where it exists (systemd 254
# and later); otherwise the script says so and skips them.
#
# Prints "systemd units verified" and exits 0 when everything is clean; exit 1 otherwise.
set -euo pipefail

here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
workspace="$(dirname "$here")"

bin="${1:-$workspace/target/debug}"
if [[ -f "$bin" ]]; then
    bin="$(dirname "$bin")"
fi
bin="$(cd "$bin" 2>/dev/null && pwd)" || {
    echo "verify.sh: no such directory: ${1:-$workspace/target/debug} (build first: cargo build -p armd)" >&2
    exit 1
}

command -v systemd-analyze >/dev/null || {
    echo "verify.sh: systemd-analyze not found (Debian: apt-get install systemd)" >&2
    exit 1
}

tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
mkdir "$tmp/units" "$tmp/root"

shopt -s nullglob
units=("$here"/*.service "$here"/*.socket "$here"/*.timer "$here"/*.target "$here"/*.path)
if ((${#units[@]} == 0)); then
    echo "verify.sh: no units in $here" >&2
    exit 1
fi

failed=0
for unit in "${units[@]}"; do
    name="$(basename "$unit")"
    # Exec*=[prefix chars]/usr/bin/NAME ... → Exec*=[prefix chars]BIN/NAME ...
    sed -E "s#^(Exec[A-Za-z]*=[-@:+!|]*)/usr/bin/#\1$bin/#" "$unit" >"$tmp/units/$name"
    # Name the missing binaries plainly (verify would too, less clearly).
    while read -r prog; do
        if [[ ! -x "$prog" ]]; then
            echo "verify.sh: $name: $prog is not built (cargo build the package that provides $(basename "$prog"))" >&2
            failed=1
        fi
    done < <(sed -nE 's#^Exec[A-Za-z]*=[-@:+!|]*([^ ]+).*#\1#p' "$tmp/units/$name")
done
((failed == 0)) || exit 1

# All units in one call, so that dependencies between them (After=, BindsTo=) resolve.
status=0
out="$(systemd-analyze verify "$tmp"/units/* 2>&1)" || status=$?
if [[ -n "$out" || $status -ne 0 ]]; then
    echo "$out" | sed "s#$tmp/units/#systemd/#g"
    echo "verify.sh: systemd-analyze verify reported problems (exit status $status)" >&2
    exit 1
fi

# sysusers: only its own "Creating user/group" lines are acceptable output.
if [[ -f "$here/armd.sysusers" ]]; then
    mkdir -p "$tmp/root/etc"
    status=0
    out="$(systemd-sysusers --root="$tmp/root" "$here/armd.sysusers" 2>&1)" || status=$?
    out="$(grep -vE "^Creating (user|group) '[^']+'" <<<"$out" || true)"
    if [[ -n "$out" || $status -ne 0 ]]; then
        echo "$out"
        echo "verify.sh: systemd-sysusers reported problems with armd.sysusers (exit status $status)" >&2
        exit 1
    fi
fi

if [[ -f "$here/armd.tmpfiles" ]]; then
    if [[ $EUID -eq 0 ]]; then
        status=0
        out="$(systemd-tmpfiles --root="$tmp/root" --create "$here/armd.tmpfiles" 2>&1)" || status=$?
        if [[ -n "$out" || $status -ne 0 ]]; then
            echo "$out"
            echo "verify.sh: systemd-tmpfiles reported problems with armd.tmpfiles (exit status $status)" >&2
            exit 1
        fi
    else
        echo "verify.sh: not root, armd.tmpfiles not checked" >&2
    fi
fi

# udev rules: `udevadm verify` (systemd 254 and later) checks their syntax; it prints
# nothing but a summary when they are clean.
rules=("$here"/*.rules)
if ((${#rules[@]} > 0)); then
    if command -v udevadm >/dev/null && udevadm verify --help >/dev/null 2>&1; then
        status=0
        out="$(udevadm verify --no-summary --resolve-names=never "${rules[@]}" 2>&1)" || status=$?
        if [[ -n "$out" || $status -ne 0 ]]; then
            echo "$out"
            echo "verify.sh: udevadm verify reported problems with the udev rules (exit status $status)" >&2
            exit 1
        fi
    else
        echo "verify.sh: udevadm verify not available (Debian: apt-get install udev, systemd >= 254), udev rules not checked" >&2
    fi
fi

echo "systemd units verified"
