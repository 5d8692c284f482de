#!/usr/bin/env bash
# tests/test_meshes_absent.sh BINARY... - every [meshes] test case of each Catch2 binary, run
# against an empty CLOUD_MESH_DIR as a user's clone without scripts/fetch_meshes.sh has it:
# each must exit 77 (the skip code) after printing "skipped: NAME not found". A case that
# passes, fails or crashes without its mesh fails this test.
set -uo pipefail
empty=$(mktemp -d)
trap 'rm -rf "$empty"' EXIT
cases=0 bad=0
for bin in "$@"; do
    while IFS= read -r name; do
        [ -n "$name" ] || continue
        cases=$((cases + 1))
        spec=$(sed 's/[],[\\]/\\&/g' <<<"$name")  # a Catch2 test spec: escape , [ ] and \
        out=$(CLOUD_MESH_DIR="$empty" "$bin" "$spec" 2>&1)
        rc=$?
        if [ $rc -ne 77 ] || ! grep -q '^skipped: .* not found (scripts/fetch_meshes.sh)' <<<"$out"; then
            echo "FAIL: $(basename "$bin") \"$name\" without its mesh: exit $rc (expected 77 and 'skipped: NAME not found')"
            tail -5 <<<"$out"
            bad=$((bad + 1))
        else
            echo "ok: $(basename "$bin") \"$name\": $(grep -m1 '^skipped:' <<<"$out")"
        fi
    done < <("$bin" "[meshes]" --list-test-names-only 2>/dev/null)
done
if [ $cases -eq 0 ]; then
    echo "FAIL: no [meshes] test case found in $*"
    exit 1
fi
echo "$cases [meshes] cases, $bad did not skip cleanly"
[ $bad -eq 0 ]
