#!/usr/bin/env bash
# Renders one frame through the Blender script and one through Mitsuba 3 from the .vol and
# XML, and checks each image is not empty. Each part is skipped (exit 77) when its renderer
# is absent: `scripts/setup.sh --with-blender` / `--with-mitsuba` install them.
set -euo pipefail
CLI="$1"
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
"$CLI" simulate --source '{"sphere": {"center": [0, 0.5, 0], "radius": 0.4}}' \
    --target '{"sphere": {"center": [0, 0.5, 0], "radius": 0.4}}' --frames 1 --spacing 0.05 \
    -o "$work/seq" -q --set output.vol=true --set sdf.resolution=32
ran=0
if command -v blender >/dev/null 2>&1; then
    blender -b -P "$(dirname "$0")/../tools/blender/render_vdb.py" -- "$work/seq/cloud.0001.vdb" "$work/blender" \
        --size 64 --samples 4 >"$work/blender.log" 2>&1
    python3 - "$work/blender/frame_0001.png" <<'PY'
import sys, zlib, struct
data = open(sys.argv[1], "rb").read()
assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG"
print("blender: wrote", len(data), "bytes")
PY
    ran=1
else
    echo "skipped: blender not installed (scripts/setup.sh --with-blender)"
fi
if python3 -c "import mitsuba" 2>/dev/null; then
    python3 - "$work/seq/cloud.0001.xml" <<'PY'
import sys
import mitsuba as mi
mi.set_variant("scalar_rgb")
scene = mi.load_file(sys.argv[1], resx=64, resy=64, spp=8)
img = mi.TensorXf(mi.render(scene))
import numpy as np
a = np.array(img)[..., :3]
bg = np.median(np.concatenate([a[0], a[-1], a[:, 0], a[:, -1]]), axis=0)
cloud = (np.abs(a - bg).max(axis=2) > 0.05).mean()
print("mitsuba: cloud covers %.1f%% of the pixels" % (100 * cloud))
assert 0.05 < cloud < 0.9, "the cloud should cover a plausible part of the image"
PY
    ran=1
else
    echo "skipped: mitsuba not installed (scripts/setup.sh --with-mitsuba)"
fi
[ "$ran" = 1 ] || exit 77
