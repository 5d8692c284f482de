#!/usr/bin/env bash
# A full disk (a 400 KB tmpfs): the write fails with a clear error naming the file, the frames
# written before stay intact and readable, no temporary file is left, and the run resumes from
# its last checkpoint (in a roomier copy) to the same frames as a run that never failed.
# Needs a tmpfs mount: as root, or in an unprivileged mount namespace; skipped (77) otherwise.
set -u
CLI="$1"
if [ "${2:-}" != "--inside" ]; then
    if unshare -rm true 2>/dev/null; then exec unshare -rm bash "$0" "$CLI" --inside; fi
    if [ "$(id -u)" = 0 ]; then exec bash "$0" "$CLI" --inside; fi
    echo "skipped: cannot mount a small tmpfs here"; exit 77
fi
work=$(mktemp -d)
cleanup() { umount "$work/disk" 2>/dev/null; rm -rf "$work"; }
trap cleanup EXIT
fail() { echo "FAILED: $*"; exit 1; }
mkdir -p "$work/disk"
mount -t tmpfs -o size=640k tmpfs "$work/disk" 2>/dev/null || { echo "skipped: cannot mount a tmpfs"; exit 77; }
common=(--source '{"sphere": {"center": [0, 0, 0], "radius": 0.3}}'
        --target '{"box": {"min": [-0.25, -0.25, -0.25], "max": [0.25, 0.25, 0.25]}}'
        --spacing 0.04 -q --set sdf.resolution=32 --set output.checkpoint_every=2)
"$CLI" simulate "${common[@]}" --frames 200 -o "$work/disk/out" >"$work/log" 2>&1
rc=$?
cat "$work/log"
[ "$rc" -ne 0 ] || fail "a full disk must fail the run"
grep -q "cloudmorph: error: '$work/disk/out/.*': write failed (disk full?)" "$work/log" || fail "no clear message"
ls -a "$work/disk/out" | grep -q '\.tmp\.' && fail "a temporary file was left behind"
frames=$(ls "$work/disk/out"/cloud.*.vdb | wc -l)
[ "$frames" -ge 3 ] || fail "expected some frames before the disk filled, got $frames"
for f in "$work/disk/out"/cloud.*.vdb; do "$CLI" info "$f" >/dev/null || fail "$f is not intact"; done
[ -f "$work/disk/out/checkpoint.cmck" ] || fail "no checkpoint"
echo "full disk after $frames frames: error reported, frames intact"
cp -r "$work/disk/out" "$work/out"
"$CLI" simulate --resume "$work/out" --frames 24 -q || fail "resume failed"
# The reference is the same 200-frame shot (its arrival plan, the travel and fill speeds, is
# made for the shot's length), of which the resumed run computes frames up to 24.
"$CLI" simulate "${common[@]}" --frames 200 --set output.vdb_every=12 -o "$work/ref" || fail "reference run failed"
for f in 0012 0024; do
    a=$("$CLI" info "$work/out/cloud.$f.vdb" | tail -n +2)
    b=$("$CLI" info "$work/ref/cloud.$f.vdb" | tail -n +2)
    [ "$a" = "$b" ] || fail "frame $f differs after the resume"
done
echo "resumed to frame 24: frames 12 and 24 match the uninterrupted run"
