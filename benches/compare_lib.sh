# Shared by the bench scripts that time a pdd command against a Python reference.
# compare RUNS FRAMES LABEL_A "CMD_A" LABEL_B "CMD_B" ["CLEANUP"]: runs both commands RUNS
# times, alternating, with CLEANUP (e.g. removing their outputs) before each, untimed, and
# prints the median wall time and frames/s of each and their ratio; the medians are left in
# COMPARE_A and COMPARE_B.
median() { sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
compare() {
    local runs=$1 frames=$2 la=$3 ca=$4 lb=$5 cb=$6 cleanup=${7:-:} a=() b=() s e i
    for i in $(seq "$runs"); do
        eval "$cleanup"; s=$(date +%s.%N); eval "$ca" > /dev/null; e=$(date +%s.%N); a+=("$(echo "$e - $s" | bc -l)")
        eval "$cleanup"; s=$(date +%s.%N); eval "$cb" > /dev/null; e=$(date +%s.%N); b+=("$(echo "$e - $s" | bc -l)")
    done
    local ta tb
    ta=$(printf '%s\n' "${a[@]}" | median); tb=$(printf '%s\n' "${b[@]}" | median)
    printf '%-22s median %.2f s  %9.0f frames/s\n' "$la:" "$ta" "$(echo "$frames / $ta" | bc -l)"
    printf '%-22s median %.2f s  %9.0f frames/s\n' "$lb:" "$tb" "$(echo "$frames / $tb" | bc -l)"
    printf 'ratio: %.1fx\n' "$(echo "$tb / $ta" | bc -l)"
    COMPARE_A=$ta COMPARE_B=$tb
}
