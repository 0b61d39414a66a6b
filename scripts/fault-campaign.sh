#!/bin/sh
# The fault campaign of issue 18, its tables written into docs/faults.md (between the
# campaign markers; the rest of the file is kept): every case of
# missions/faults/campaign.ron on the simulator and of missions/faults/bus.ron on the
# emulated robot, on the standstill, riding and cooperative-riding missions, RUNS seeds
# each (default 5). Exits 2 when a run broke a campaign rule (the tables say which).
#
#   scripts/fault-campaign.sh [RUNS]
set -eu
cd "$(dirname "$0")/.."
runs="${1:-5}"
cargo build --release --quiet
bin=target/release/draisine
tables=$(mktemp)
trap 'rm -f "$tables" "$tables.doc"' EXIT
status=0
for m in standstill riding cooperative; do
    for c in "campaign.ron:" "bus.ron:--emulate"; do
        file=${c%%:*}
        extra=${c#*:}
        # shellcheck disable=SC2086 # $extra is one optional flag
        if ! "$bin" sweep "missions/faults/$m.ron" --faults "missions/faults/$file" \
            --runs "$runs" --markdown $extra >>"$tables"; then
            status=2
        fi
        echo >>"$tables"
    done
done
doc=docs/faults.md
begin='<!-- campaign:begin (scripts/fault-campaign.sh writes this part) -->'
end='<!-- campaign:end -->'
awk -v begin="$begin" -v end="$end" -v tables="$tables" '
    $0 == begin { print; while ((getline line < tables) > 0) print line; skip = 1; next }
    $0 == end { skip = 0 }
    !skip { print }
' "$doc" >"$tables.doc"
mv "$tables.doc" "$doc"
echo "docs/faults.md: tables of $runs runs per case written"
exit "$status"
