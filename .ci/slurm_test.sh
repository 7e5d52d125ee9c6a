#!/usr/bin/env bash
# The quick convergence study on a real (single-node) Slurm cluster, called
# by .ci/run after the plain quick study (whose results.csv it compares
# against). Needs root; installs slurm-wlm and munge when missing.
#
# 1. Start munged, slurmctld and slurmd (.ci/slurm_cluster.sh); stop them on
#    exit, whatever happens.
# 2. Set the plain run's results.csv aside, remove the case folders, and run
#    `cargo xtask study convergence --quick --slurm`: an array of one task
#    per case and the dependent report job. Wait for both.
# 3. Every task ended with exit code 0; the merged results.csv equals the
#    plain one in every column but the wall time; no claim, .partial or
#    .tmp is left.
# 4. Submit again: every task finds its case complete and computes nothing
#    (no "done in" in its log, case folders untouched); the report is
#    written again.
# 5. A task on the study pipeline (`cargo xtask stress --quick --scheme
#    paper --slurm`): every array task and the report job end with exit 0;
#    the tasks compute every planned case, the report job none of them
#    (only the fine column, live), and the report is written.
# 6. A task past its time limit (a small study in a temp copy of the
#    layout: two short cases, then two long ones, one task, a 1-minute
#    limit): Slurm ends it (TIMEOUT); at SIGTERM the task releases the claim
#    of the case it was running and names it; the short cases are kept, the
#    report job lists the long ones under "Cases not finished".
set -euo pipefail
cd "$(dirname "$0")/.."
# shellcheck source=.ci/slurm_cluster.sh
source .ci/slurm_cluster.sh
trap slurm_down EXIT

study=convergence
out=reports/$study-quick
# Every study's case folders: reports/cases/ (shared).
cases=reports/cases
plain=${1:-$out/results.csv}
[ -s "$plain" ] || { echo "slurm test: no plain results.csv at $plain (run the quick study first)"; exit 1; }

fail() { echo "slurm test: FAILED: $*" >&2; exit 1; }

# Wait until jobs have left the queue (up to $2 s).
wait_jobs() {
    local ids=$1 secs=$2
    for _ in $(seq "$secs"); do
        [ -z "$(squeue -h -j "$ids" 2>/dev/null)" ] && return 0
        sleep 1
    done
    squeue
    fail "jobs $ids still queued after $secs s"
}

# "<state> <exit code>" of every task of a job, one line each.
job_states() {
    scontrol -o show job "$1" | sed -nE 's/.*JobState=([A-Z_]+).* ExitCode=([0-9:]+).*/\1 \2/p'
}

# results.csv without the wall-time column, rows sorted.
numbers() {
    awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "wall_s") w = i }
             { s = ""; for (i = 1; i <= NF; i++) if (i != w) s = s (s == "" ? "" : ",") $i; print s }' "$1" \
        | { read -r header; echo "$header"; sort; }
}

# Submit with the given extra arguments; sets array_id and report_id.
submit() {
    local text
    text=$(cargo xtask study "$study" --quick --slurm "$@")
    echo "$text"
    array_id=$(echo "$text" | sed -nE 's/^submitted: array job ([0-9]+).*/\1/p')
    report_id=$(echo "$text" | sed -nE 's/.*report job ([0-9]+).*/\1/p')
    [ -n "$array_id" ] && [ -n "$report_id" ] || fail "no job ids in the output of --slurm"
}

echo "== slurm: start a single-node cluster"
slurm_up
sinfo

work=$SLURM_CI_DIR/work
mkdir -p "$work"
cp "$plain" "$work/plain-results.csv"

echo "== slurm: the quick study as a job array (dry run first)"
cargo xtask study "$study" --quick --slurm --dry-run --time 00:20:00 >"$work/dry-run.txt"
grep -q '^#SBATCH --array=1-' "$work/dry-run.txt" || fail "dry run printed no array script"
grep -q 'dry run: nothing submitted' "$work/dry-run.txt" || fail "dry run did not say it submitted nothing"
[ -z "$(squeue -h)" ] || fail "the dry run submitted something"
cat "$out/slurm/array.sh"

echo "== slurm: a script refuses another binary, or one of another solver source (exit 3, nothing run)"
for what in BIN_SHA256 SOURCE_HASH; do
    sed "s/^$what=.*/$what=0123456789abcdef/" "$out/slurm/array.sh" >"$work/wrong.sh"
    code=0
    SLURM_ARRAY_TASK_ID=1 SLURM_ARRAY_TASK_COUNT=1 SLURM_JOB_ID=0 bash "$work/wrong.sh" >"$work/wrong.out" 2>&1 || code=$?
    [ "$code" = 3 ] || { cat "$work/wrong.out"; fail "a wrong $what: exit $code, expected 3"; }
    grep -q '0123456789abcdef; resubmit with: cargo xtask study convergence --quick --slurm' "$work/wrong.out" \
        || { cat "$work/wrong.out"; fail "a wrong $what: the refusal does not say why and how to resubmit"; }
    grep -q 'already complete' "$work/wrong.out" && fail "a wrong $what: the study ran anyway"
    echo "wrong $what refused: $(cat "$work/wrong.out")"
done

# The quick study's own case folders (by the case ids of its results.csv)
# go, so that the array computes them again; other studies' stay.
awk -F, 'NR == 1 { for (i = 1; i <= NF; i++) if ($i == "case_id") c = i; next } c && $c != "" { print $c }' "$plain" \
    | sort -u | while read -r id; do rm -rf "${cases:?}/$id"; done
rm -rf "$out/results.csv" "$out/README.md"
start=$(date +%s.%N)
submit --time 00:20:00
wait_jobs "$array_id,$report_id" 1800
end=$(date +%s.%N)
slurm_s=$(awk -v a="$start" -v b="$end" 'BEGIN { print b - a }')
tasks=$(job_states "$array_id" | wc -l)
echo "array $array_id: $tasks tasks; report $report_id; $(printf %.1f "$slurm_s") s from submission to the report"
bad=$(job_states "$array_id" | grep -vc '^COMPLETED 0:0$' || true)
[ "$bad" = 0 ] || { job_states "$array_id"; tail -n 20 "$out"/slurm/logs/task-"$array_id"_*.out; fail "$bad array task(s) did not complete with exit 0"; }
[ "$(job_states "$report_id")" = "COMPLETED 0:0" ] || { cat "$out/slurm/logs/report-$report_id.out"; fail "report job: $(job_states "$report_id")"; }
computed=$(cat "$out"/slurm/logs/task-"$array_id"_*.out | grep -c ': done in ' || true)
echo "cases computed by the tasks: $computed"

echo "== slurm: merged results.csv against the plain run's (all columns but wall_s)"
numbers "$work/plain-results.csv" >"$work/plain.txt"
numbers "$out/results.csv" >"$work/slurm.txt"
if ! diff "$work/plain.txt" "$work/slurm.txt" >"$work/diff.txt"; then
    head -n 20 "$work/diff.txt"
    fail "results.csv through Slurm differs from the plain run's"
fi
rows=$(($(wc -l <"$work/slurm.txt") - 1))
[ "$rows" -gt 0 ] || fail "results.csv has no rows"
[ "$computed" -gt 0 ] || fail "no task computed a case"
grep -q '## Cases not finished' "$out/README.md" && fail "the report lists cases not finished"
left=$(find "$cases" -maxdepth 1 \( -name '*.claim*' -o -name '*.partial' -o -name '*.tmp' -o -name '*.old' \) | wc -l)
[ "$left" = 0 ] || fail "left in $cases/: $(find "$cases" -maxdepth 1 -name "*.*")"
echo "equal: $rows rows, every number but wall_s"

echo "== slurm: a second submission runs nothing"
find "$cases" -name case.json -printf '%p %T@\n' | sort >"$work/stamps-before.txt"
submit --time 00:20:00
wait_jobs "$array_id,$report_id" 600
find "$cases" -name case.json -printf '%p %T@\n' | sort >"$work/stamps-after.txt"
diff -q "$work/stamps-before.txt" "$work/stamps-after.txt" >/dev/null || fail "case folders changed on the second submission"
again=$(cat "$out"/slurm/logs/task-"$array_id"_*.out | grep -c ': done in ' || true)
[ "$again" = 0 ] || fail "the second submission computed $again case(s)"
skipped=$(cat "$out"/slurm/logs/task-"$array_id"_*.out | grep -c '^0 cases to run, 1 already complete' || true)
[ "$skipped" = "$tasks" ] || fail "expected $tasks tasks to say '0 cases to run, 1 already complete', $skipped did"
[ "$(job_states "$report_id")" = "COMPLETED 0:0" ] || fail "second report job: $(job_states "$report_id")"
numbers "$out/results.csv" >"$work/slurm2.txt"
diff -q "$work/plain.txt" "$work/slurm2.txt" >/dev/null || fail "results.csv changed on the second submission"
echo "second submission: $tasks tasks, 0 cases computed, case folders untouched"

echo "== slurm: a task on the study pipeline (cargo xtask stress --quick --scheme paper --slurm)"
task_out=reports/stress-quick
# a task replaces its report folder whole, so its scripts and logs live apart
task_slurm=reports/slurm/stress-quick
rm -rf "$task_out"
text=$(cargo xtask stress --quick --scheme paper --slurm --time 00:20:00)
echo "$text"
array_id=$(echo "$text" | sed -nE 's/^submitted: array job ([0-9]+).*/\1/p')
report_id=$(echo "$text" | sed -nE 's/.*report job ([0-9]+).*/\1/p')
[ -n "$array_id" ] && [ -n "$report_id" ] || fail "stress --slurm: no job ids in its output"
planned=$(echo "$text" | sed -nE 's/^([0-9]+) cases planned, ([0-9]+) complete already.*/\1/p')
already=$(echo "$text" | sed -nE 's/^([0-9]+) cases planned, ([0-9]+) complete already.*/\2/p')
[ -n "$planned" ] && [ "$planned" -gt 0 ] || fail "stress --slurm: no planned cases in its output"
wait_jobs "$array_id,$report_id" 1800
bad=$(job_states "$array_id" | grep -vc '^COMPLETED 0:0$' || true)
[ "$bad" = 0 ] || { job_states "$array_id"; tail -n 20 "$task_slurm"/logs/task-"$array_id"_*.out; fail "stress: $bad array task(s) did not complete with exit 0"; }
[ "$(job_states "$report_id")" = "COMPLETED 0:0" ] || { cat "$task_slurm/logs/report-$report_id.out"; fail "stress report job: $(job_states "$report_id")"; }
# a case ends "done in" or, where the scheme fails on purpose, "FAULT after"
finished() { cat "$@" | grep -cE ': (done in|FAULT after) ' || true; }
by_tasks=$(finished "$task_slurm"/logs/task-"$array_id"_*.out)
by_report=$(finished "$task_slurm/logs/report-$report_id.out")
[ "$by_tasks" = "$((planned - already))" ] || fail "stress: the array tasks computed $by_tasks cases, expected $((planned - already)) ($planned planned, $already complete before)"
[ "$by_report" = 0 ] || { cat "$task_slurm/logs/report-$report_id.out"; fail "stress: the report job computed $by_report case(s) the array had computed"; }
grep -q 'fine_column' "$task_slurm/logs/report-$report_id.out" || fail "stress: the report job did not run the fine column"
# each task shares only its allocation (--cpus-per-task 1), which this cluster does not enforce
[ "$(cat "$task_slurm"/logs/task-"$array_id"_*.out | grep -c 'cases (paper) on 1 threads')" = "$(job_states "$array_id" | wc -l)" ] \
    || fail "stress: an array task did not keep to its one CPU: $(grep -h 'cases (paper) on' "$task_slurm"/logs/task-"$array_id"_*.out | sort | uniq -c)"
test -s "$task_out/README.md" || fail "stress: no report at $task_out/README.md"
grep -q '^# Stress tests' "$task_out/README.md" || fail "stress: $task_out/README.md is not the stress report"
echo "stress through Slurm: $(job_states "$array_id" | wc -l) array tasks computed $by_tasks of $planned cases, the report job none; $task_out/README.md written"

echo "== slurm: a task past its time limit"
tl=$SLURM_CI_DIR/timelimit
mkdir -p "$tl/studies/scenes" "$tl/xtask"
cp studies/scenes/koshizuka_oka_1996.toml "$tl/studies/scenes/ko.toml"
cat >"$tl/studies/timelimit.toml" <<'STUDY'
name = "timelimit"
description = "a task past its time limit: two short cases, then two of minutes"
spacings_m = [0.01]
kernels = ["cubic", "wendland"]

[[experiment]]
key = "short"
title = "short cases"
scene = "scenes/ko.toml"
end_time_s = 0.35

[[experiment.probe]]
name = "front_x_m"
label = "surge front"
no_reference = "time-limit test: not scored"

[[experiment]]
key = "long"
title = "a case longer than the time limit"
scene = "scenes/ko.toml"
# to 100 s of flow with dt <= 0.2 ms: about 500,000 steps, minutes on one
# core. At CFL 0.1 alone it once finished in 59.7 s on a quiet machine, and
# with dt <= 0.4 ms (260,000 steps) in 77.0 s (2026-12-24), before Slurm
# ended the task: both too close to the 1-minute limit. At 0.2 ms the run
# takes 14 s to t = 10 s on 2 threads (stable: no fault), so well over two
# minutes to 100 s on one.
end_time_s = 100.0
overrides = { "numerics.dt_max_s" = 0.0002 }

[[experiment.probe]]
name = "front_x_m"
label = "surge front"
no_reference = "time-limit test: not scored"
STUDY
tl_out=$tl/reports/timelimit
# the binary cargo built, pointed at the temp layout (cargo run would point it back)
text=$(CARGO_MANIFEST_DIR=$tl/xtask target/release/xtask study timelimit --slurm --array-size 1 --time 1)
echo "$text"
array_id=$(echo "$text" | sed -nE 's/^submitted: array job ([0-9]+).*/\1/p')
report_id=$(echo "$text" | sed -nE 's/.*report job ([0-9]+).*/\1/p')
wait_jobs "$array_id,$report_id" 300
state=$(job_states "$array_id")
echo "array task: $state"
[[ "$state" == TIMEOUT* ]] || { cat "$tl_out"/slurm/logs/task-*.out; fail "the task was not ended by its time limit: $state"; }
grep -q 'DUE TO TIME LIMIT' "$tl_out/slurm/logs/task-${array_id}_1.out" || fail "no time-limit line in the task's log"
done_tl=$(find "$tl/reports/cases" -mindepth 1 -maxdepth 1 -type d ! -name '*.*' | wc -l)
[ "$done_tl" = 2 ] || fail "expected the 2 short cases kept, found $done_tl case folders"
[ "$(job_states "$report_id")" = "COMPLETED 0:0" ] || { cat "$tl_out"/slurm/logs/report-*.out; fail "report job after a timeout: $(job_states "$report_id")"; }
grep -A4 '## Cases not finished' "$tl_out/README.md" || fail "the report does not list the case that ran out of time"
for k in cubic wendland; do
    grep -qF "(long $k dr=0.01 [numerics.dt_max_s=0.0002])" "$tl_out/README.md" || fail "the long $k case is not listed as not finished"
done
grep -q '2 of 4 planned cases have no case folder' "$tl_out/README.md" || fail "the report does not count 2 of 4 cases missing"
# Slurm's SIGTERM: the task releases the claim of the case it was running
grep -q 'SIGTERM (a Slurm time limit or scancel, or kill): 1 running case(s) lost, their claims released: koshizuka_oka_1996-cubic-100-' \
    "$tl_out/slurm/logs/task-${array_id}_1.out" || fail "the task did not say which case it lost at SIGTERM"
[ -z "$(find "$tl/reports/cases" -name '*.claim*')" ] || fail "a claim is left after SIGTERM: $(ls "$tl/reports/cases")"
echo "time limit: task $state, the 2 short cases kept, the 2 long ones listed as not finished"

echo "slurm test: passed (quick study through Slurm: $(printf %.1f "$slurm_s") s, $tasks array tasks on $(nproc) CPUs)"
