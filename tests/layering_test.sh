#!/usr/bin/env bash
# The layering of DESIGN.md §2, on the sources: production code under common/ and services/
# includes nothing of sim/ or tools/ (the unit tests beside it, *_test.cc, may use the
# simulators), and nothing under common/ or services/ includes a header of tests/.
#   bash tests/layering_test.sh SOURCE_DIR
set -euo pipefail
cd "$1"
include='^[[:space:]]*#[[:space:]]*include[[:space:]]*["<]'
status=0
report() {  # report WHAT MATCHES: says which lines break the rule
  if [[ -n $2 ]]; then
    printf '%s (DESIGN.md §2):\n%s\n' "$1" "$2"
    status=1
  fi
}
report "production code under common/ or services/ includes sim/ or tools/" \
  "$(grep -rnE "${include}(sim|tools)/" common services --include='*.cc' --include='*.h' |
     grep -vE '^[^:]*_test\.cc:' || true)"
report "code under common/ or services/ includes a header of tests/" \
  "$(grep -rnE "${include}tests/" common services --include='*.cc' --include='*.h' || true)"
[[ $status -eq 0 ]] && echo "layering: common/ and services/ include no sim/, tools/ or tests/"
exit $status
