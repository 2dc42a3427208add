# Shell helpers shared by the script tests (sourced, not run).

# summary.json without the fields that measure time, as one line of sorted JSON: what two
# runs of the same configuration must agree on.
strip_summary() {
  /usr/bin/python3 -c "
import json, sys
j = json.load(open(sys.argv[1]))
for k in ('wall_seconds', 'updates_per_second', 'steps_per_second'):
    j.pop(k, None)
print(json.dumps(j, sort_keys=True))" "$1"
}
