#!/usr/bin/env bash
# Run named phases one after the other, timing each, and print the time per phase at the end
# (also when a phase fails: the phases that ran, the one that failed, and its exit status).
#
#   bash scripts/timed-phases.sh "set-up" make setup -- "unit tests" pytest ... -- ...
#
# Arguments: NAME COMMAND... separated by a lone `--`. Stops at the first failing phase and exits
# with its status. Times are wall-clock seconds (date +%s.%N).
set -u

names=() secs=() status=0
run_phase() {
    local name=$1; shift
    local t0 t1
    t0=$(date +%s.%N)
    "$@"
    status=$?
    t1=$(date +%s.%N)
    names+=("$name")
    secs+=("$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')")
}

summary() {
    local total=0 i
    printf '\ntime per phase (wall clock):\n'
    for i in "${!names[@]}"; do
        printf '  %-14s %7s s\n' "${names[$i]}" "${secs[$i]}"
        total=$(awk -v a="$total" -v b="${secs[$i]}" 'BEGIN { printf "%.1f", a + b }')
    done
    printf '  %-14s %7s s%s\n' "total" "$total" "$([ "$status" -ne 0 ] && echo " (stopped: '${names[-1]}' exited $status)")"
}

phase=()
while [ $# -gt 0 ]; do
    if [ "$1" = "--" ]; then
        run_phase "${phase[@]}"
        phase=()
        [ "$status" -ne 0 ] && break
    else
        phase+=("$1")
    fi
    shift
done
if [ "$status" -eq 0 ] && [ ${#phase[@]} -gt 0 ]; then
    run_phase "${phase[@]}"
fi
summary
exit "$status"
