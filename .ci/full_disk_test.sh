#!/usr/bin/env bash
# A study on a full file system (a small tmpfs: needs root), called by
# .ci/run: the run stops with exit code 3 (environment failure, not 2: bad
# input) and a message naming the file and the case; no .partial folder,
# claim or temporary file is left; once there is space, the same command
# resumes (the finished case is kept, the other one computed).
set -euo pipefail
cd "$(dirname "$0")/.."
bin=$(pwd)/target/release/xtask
[ -x "$bin" ] || { echo "full-disk test: $bin not built"; exit 1; }
fail() { echo "full-disk test: FAILED: $*" >&2; exit 1; }

d=$(mktemp -d /tmp/isph-fulldisk.XXXXXX)
mnt=$d/fs
mounted=""
cleanup() {
    if [ -n "$mounted" ]; then umount "$mnt" || true; fi
    rm -rf "$d"
}
trap cleanup EXIT

layout() { # $1: root
    mkdir -p "$1/studies/scenes" "$1/xtask"
    cp studies/scenes/koshizuka_oka_1996.toml "$1/studies/scenes/ko.toml"
    cat >"$1/studies/full.toml" <<'STUDY'
name = "full"
description = "full-disk test: two short cases"
spacings_m = [0.01]
kernels = ["cubic", "wendland"]
end_time_s = 0.35

[[experiment]]
key = "exp1"
title = "full-disk test"
scene = "scenes/ko.toml"

[[experiment.probe]]
name = "front_x_m"
label = "surge front"
no_reference = "full-disk test: not scored"
STUDY
}
run() { # $1: root; prints stderr; returns the exit code
    CARGO_MANIFEST_DIR=$1/xtask "$bin" study full --jobs 1 --threads 1 >/dev/null 2>"$d/err.txt" || return $?
}

# 1. The size of a case folder, measured on the ordinary disk.
layout "$d/measure"
run "$d/measure" || { cat "$d/err.txt"; fail "the study does not run on an ordinary disk"; }
case_kb=$(du -sk "$d"/measure/reports/cases/* | sort -n | tail -1 | cut -f1)
inputs_kb=$(du -sk "$d/measure/studies" | cut -f1)
size_kb=$((inputs_kb + case_kb * 3 / 2 + 32))
echo "a case folder: $case_kb KB; file system of $size_kb KB: room for one case, not two"

# 2. On a file system with room for one case: exit 3, the file and the case named.
mkdir -p "$mnt"
mount -t tmpfs -o size="${size_kb}k" tmpfs "$mnt"
mounted=1
layout "$mnt"
code=0
run "$mnt" || code=$?
cat "$d/err.txt"
[ "$code" = 3 ] || fail "exit code $code on a full disk, expected 3"
grep -q 'No space left on device' "$d/err.txt" || fail "the error does not say the disk is full"
grep -q "$mnt/reports/cases/" "$d/err.txt" || fail "the error does not name the file"
grep -qE 'case koshizuka_oka_1996-(cubic|wendland)-100-[0-9a-f]{16}' "$d/err.txt" || fail "the error does not name the case"
grep -q 'run the same command again' "$d/err.txt" || fail "the error does not say how to resume"
left=$(find "$mnt/reports" \( -name '*.partial' -o -name '*.tmp' -o -name '*.claim*' -o -name '*.old' \) | wc -l)
[ "$left" = 0 ] || fail "left behind: $(find "$mnt/reports" \( -name '*.partial' -o -name '*.tmp' -o -name '*.claim*' \))"
done1=$(find "$mnt/reports/cases" -mindepth 1 -maxdepth 1 -type d | wc -l)
[ "$done1" = 1 ] || fail "expected 1 complete case kept, found $done1"

# 3. Room again: the same command resumes.
mount -o remount,size=256m "$mnt"
run "$mnt" || { cat "$d/err.txt"; fail "the study did not resume once there was space"; }
grep -q '1 cases to run, 1 already complete' "$d/err.txt" || { cat "$d/err.txt"; fail "the resumed run recomputed the kept case"; }
[ -s "$mnt/reports/full/README.md" ] || fail "no report after resuming"
echo "full-disk test: passed (exit 3 naming the file and the case; resumed, the finished case kept)"
