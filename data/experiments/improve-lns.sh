#!/bin/sh
# The improvement's two rules for picking groups (docs/improve.md, "MAPF-LNS's
# neighbourhoods"), back to back on the same machine state: PB-ECBS on 2 threads, w = 2,
# then the improvement until the run's time limit, on warehouse-20-40-10-2-2 with the
# first K agents of each scenario file. Prints one Markdown row per run: SOC / (sum of
# the agents' start-goal distances), SOC / LB, the process's wall time, the search's and
# the improvement's time, and the improvement's attempts.
#
#   sh data/experiments/improve-lns.sh BENCH_DIR [K] [SCENARIOS] [LIMITS]
#
# BENCH_DIR holds maps/ and scens/ (MovingAI); K defaults to 4000, SCENARIOS to
# "1 2 3 4 5", LIMITS to "10 20": each is the run's --time-limit in seconds, the
# improvement running until it, or +S: S seconds of improvement after the search,
# whatever the search takes (the time limit then 120 s), which compares the rules on
# the same plan (the search's plan does not depend on its speed). The binary is
# target/release/mapf (cargo build --release -p mapf-cli), or $MAPF.
set -eu
bench=$1
k=${2:-4000}
scens=${3:-1 2 3 4 5}
limits=${4:-10 20}
mapf=${MAPF:-target/release/mapf}
out=$(mktemp -d)
echo "| scenario | K | limit | rule | SOC / sum of distances | SOC / LB | wall (s) | search (s) | improvement (s) | attempts (kept) |"
echo "|---|---|---|---|---|---|---|---|---|---|"
for i in $scens; do
    for t in $limits; do
        for rule in toss adaptive; do
            stats=$out/$i-$t-$rule.json
            start=$(date +%s.%N)
            case $t in
                +*) run="--improve ${t#+} -t 120" ;;
                *) run="--improve 600 -t $t" ;;
            esac
            # shellcheck disable=SC2086 # $run is two options
            "$mapf" solve -q -m "$bench/maps/warehouse-20-40-10-2-2.map" \
                -a "$bench/scens/warehouse-20-40-10-2-2-10000agents-$i.scen" -k "$k" \
                --algo pb-ecbs --threads 2 -w 2 $run --improve-rule $rule \
                --stats "$stats" || true
            end=$(date +%s.%N)
            python3 - "$stats" "$i" "$k" "$t" "$rule" "$start" "$end" <<'EOF'
import json, sys
path, i, k, t, rule, start, end = sys.argv[1:]
wall = float(end) - float(start)
try:
    s = json.load(open(path))["stats"]
except (OSError, ValueError, KeyError):
    s = {}
imp = s.get("improve") or {}
soc, lb, dist = s.get("soc"), s.get("lb"), imp.get("sum_dist")
improve_s = (s.get("phase_ms") or {}).get("improve")
search = (s.get("runtime_ms", 0) - (improve_s or 0)) / 1e3
ratio = lambda a, b: f"{a / b:.4f}" if a and b else "-"
tries = f"{imp['tried']} ({imp['kept']})" if imp else "-"
imp_s = f"{improve_s / 1e3:.2f}" if improve_s is not None else "-"
status = "" if soc else f" ({s.get('status', 'no stats')})"
print(f"| {i} | {k} | {t} | {rule} | {ratio(soc, dist)}{status} | {ratio(soc, lb)} | {wall:.2f} | {search:.2f} | {imp_s} | {tries} |")
EOF
        done
    done
done
rm -rf "$out"
