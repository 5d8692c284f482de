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
    # Coverage measured with Blender's own image loader (no Python imaging library needed).
    blender -b --python-expr "
import bpy, sys
img = bpy.data.images.load('$work/blender/frame_0001.png')
w, h = img.size
px = list(img.pixels)
bg = px[0:3]
cloud = sum(1 for i in range(0, len(px), 4) if max(abs(px[i + k] - bg[k]) for k in range(3)) > 0.03) / (w * h)
print('blender: cloud covers %.1f%% of the pixels' % (100 * cloud))
sys.exit(0 if 0.02 < cloud < 0.9 else 1)
" >"$work/blender-check.log" 2>&1 || { cat "$work/blender-check.log"; exit 1; }
    grep "blender: cloud covers" "$work/blender-check.log"
    ran=1
else
    echo "skipped: blender not installed (scripts/setup.sh --with-blender)"
fi
# Mitsuba from scripts/setup.sh --with-mitsuba (.venv-mitsuba at the repository root), else
# a python3 that already has it.
PY3=python3
[ -x "$(dirname "$0")/../.venv-mitsuba/bin/python" ] && PY3="$(dirname "$0")/../.venv-mitsuba/bin/python"
if "$PY3" -c "import mitsuba, numpy" 2>/dev/null; then
    "$PY3" - "$work/seq/cloud.0001.xml" <<'PY'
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
