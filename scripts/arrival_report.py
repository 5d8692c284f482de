#!/usr/bin/env python3
"""scripts/arrival_report.py - the arrival suite's helpers and report (scripts/arrival.sh).

  --check-meshes SCENE          exit 1 when a mesh the scene names is missing
  --ceiling-scenes SCENE STEM   write STEM.K.tmp.json, one scene per target K whose source is that
                                target; print "K PATH" per scene
  --report OUT SCENE...         docs/ARRIVAL.md (Markdown on stdout) from OUT/{arrive,printed,cp,profile,ceiling}

Every number comes from the runs' metrics.csv and logs; every verdict is computed from them by
the rules stated in the report. Python 3 standard library only.
"""
import csv
import datetime
import json
import os
import re
import subprocess
import sys

READINGS = [("arrive", "defaults (control.approach = arrive)"), ("printed", "control.approach = printed, surface_offset = 0, fluid.surface_rest = 1 (Eqs 15-17)"),
            ("cp", "control.controller = control-particles"),
            ("profile", "fluid.surface_rest = 0.8, control.surface_steer = inward")]
TAIL = 30  # frames of the momentum tail


def expand(path):
    """${VAR} and ${VAR:-default} as the scene loader expands them."""
    def sub(m):
        name, default = m.group(1), m.group(3)
        return os.environ.get(name) or (default if default is not None else "")
    return re.sub(r"\$\{([A-Za-z_][A-Za-z0-9_]*)(:-([^}]*))?\}", sub, path)


def shapes(scene):
    return scene.get("sources", []) + scene.get("targets", [])


def check_meshes(path):
    scene = json.load(open(path))
    base = os.path.dirname(os.path.abspath(path))
    for s in shapes(scene):
        if "mesh" in s:
            p = expand(s["mesh"])
            p = p if os.path.isabs(p) else os.path.join(base, p)
            if not os.path.exists(p):
                print("arrival: skipped %s: %s not found (scripts/fetch_meshes.sh)" % (os.path.basename(path),
                                                                                      os.path.basename(p)))
                return 1
    return 0


def ceiling_scenes(path, stem):
    scene = json.load(open(path))
    base = os.path.dirname(os.path.abspath(path))
    for k, t in enumerate(scene["targets"]):
        shape = {key: v for key, v in t.items() if key not in ("frame", "arrive")}
        c = {key: v for key, v in scene.items() if key not in ("sources", "targets", "output")}
        c["sources"] = [shape]
        c["targets"] = [dict(shape, frame=0)]
        out = os.path.join(base, "%s.ceiling%d.tmp.json" % (os.path.basename(stem), k))
        json.dump(c, open(out, "w"))
        print(k, out)


def read_csv(path):
    with open(path, newline="") as f:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(f)]


def fill_count(log):
    m = re.search(r"lattice points inside at the spacing:((?: \d+)+)", log)
    return [int(x) for x in m.group(1).split()] if m else []


def segments(scene):
    """(target index, first frame, arrival frame, last frame) per target."""
    ts, frames = scene["targets"], scene["frames"]
    out = []
    for k, t in enumerate(ts):
        end = ts[k + 1]["frame"] if k + 1 < len(ts) else frames
        # A target listed at frame f drives the frames after f (frame f still shows the last).
        start = t.get("frame", 0) + (1 if k > 0 else 0)
        out.append((k, start, t.get("arrive", end), end))
    return out


def judge(rows, seg, ceiling, fill):
    k, first, arrive, end = seg
    r = [x for x in rows if first <= x["frame"] <= end]
    iou = [x["iou"] for x in r]
    at = next(x for x in r if x["frame"] == arrive)
    goal = 0.9 * ceiling
    reached = next((x["frame"] for x in r if x["iou"] >= goal), None)
    top = max(iou)
    peak = next(i for i, v in enumerate(iou) if v >= 0.98 * top)
    run, drop = 0.0, 0.0
    for v in iou[peak:]:
        run = max(run, v)
        drop = max(drop, run - v)
    mom = [x["mean_momentum"] for x in r]
    tail = sum(mom[-TAIL:]) / len(mom[-TAIL:]) / max(max(mom), 1e-30)
    last = r[-1]
    # A target no deeper than h anywhere (a plank 2h thick) has no interior particles: its
    # density is then judged by the mean over all particles (the issue's own measure).
    interior, kind = last["interior_density"], "interior"
    if interior == 0:
        interior, kind = last["mean_density"], "all"
    return {"iou": at["iou"], "ceiling": ceiling, "ok_iou": at["iou"] >= goal, "frames": reached,
            "overshoot": drop, "ok_overshoot": drop <= 0.02, "tail": tail, "ok_tail": tail <= 0.02,
            "density": last["mean_density"], "interior": interior, "interior_kind": kind,
            "ok_density": abs(interior - 1) <= 0.05, "count": int(last["count"]), "fill": fill,
            "ok_count": fill > 0 and abs(last["count"] - fill) <= 0.01 * fill,
            "ms": sum(x["ms_frame"] for x in rows[1:]) / max(1, len(rows) - 1), "arrive": arrive}


def mark(ok):
    return "yes" if ok else "**no**"


def report(out, scenes):
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True).stdout.strip()
    except OSError:
        commit = "?"
    p = print
    p("# The arrival suite\n")
    p("Generated by `bash scripts/arrival.sh` (scripts/arrival_report.py) on %s at commit %s, on %s; do not edit "
      "by hand. The scenes are `bench/scenes/arrival/*.json` (5 cm spacing, h = 10 cm, 30 fps, shot lengths as a "
      "user gives them: 240 frames within 1 m, 360 for 3 m, 600 for 12 m)." %
      (datetime.date.today().isoformat(), commit or "?", os.uname().nodename if hasattr(os, "uname") else "?"))
    p("\nPer pair and target, with the defaults: the IoU at the arrival frame (the target's `arrive`, else the "
      "next target's frame or the last) against the **ceiling**, the IoU of the target filled on the lattice at "
      "the same spacing and splatted the same way; the frame it first reaches 0.9 x ceiling; the **overshoot** "
      "(the largest IoU drop after the first frame within 2%% of the segment's best); the momentum **tail** (mean "
      "momentum of the segment's last %d frames over its peak); the mean density rho/rho0 of all particles and of "
      "those deeper than h (interior; for a target with none deeper than h, the mean over all particles is "
      "judged); the count against the target's lattice fill; ms per frame on this "
      "machine (2 cores, whole frame: control, PBF, phase, splat, metrics)." % TAIL)
    p("\nCriteria (issue #17): IoU >= 0.9 x ceiling by the arrival frame; overshoot <= 0.02; tail <= 2%; "
      "interior density within 5% of rho0 (the mean over all particles counts the surface layer, whose kernel "
      "support is half empty: a lattice fill's own mean is 0.87-0.91); count within 1% of the fill.\n")
    results, skipped = {}, []
    for path in scenes:
        name = os.path.splitext(os.path.basename(path))[0]
        scene = json.load(open(path))
        d = os.path.join(out, "arrive", name)
        if os.path.exists(os.path.join(out, "skipped", name)) or not os.path.exists(os.path.join(d, "metrics.csv")):
            skipped.append(name)
            continue
        fills = fill_count(open(d + ".log").read())
        for seg in segments(scene):
            k = seg[0]
            crow = read_csv(os.path.join(out, "ceiling", "%s.%d" % (name, k), "metrics.csv"))[0]
            row = {}
            for reading, _ in READINGS:
                f = os.path.join(out, reading, name, "metrics.csv")
                if os.path.exists(f):
                    row[reading] = judge(read_csv(f), seg, crow["iou"], fills[k] if k < len(fills) else 0)
            results[(name, k)] = row
    p("| pair | target | ceiling | IoU at frame | >= 0.9 ceiling | reached at | overshoot | tail | density "
      "(interior) | count / fill | ms/frame |")
    p("|---|---|---|---|---|---|---|---|---|---|---|")
    passed = 0
    for (name, k), row in results.items():
        a = row["arrive"]
        ok = a["ok_iou"] and a["ok_overshoot"] and a["ok_tail"] and a["ok_density"] and a["ok_count"]
        passed += ok
        p("| %s | %d | %.3f | %.3f @ %d | %s | %s | %.3f %s | %.1f%% %s | %.3f (%s) %s | %d / %d %s | %.1f |" %
          (name, k, a["ceiling"], a["iou"], a["arrive"], mark(a["ok_iou"]),
           "-" if a["frames"] is None else str(a["frames"]), a["overshoot"], mark(a["ok_overshoot"]),
           100 * a["tail"], mark(a["ok_tail"]), a["density"],
           ("%.3f" if a["interior_kind"] == "interior" else "none: all %.3f") % a["interior"], mark(a["ok_density"]),
           a["count"],
           a["fill"], mark(a["ok_count"]), a["ms"]))
    p("\nAll five criteria met: %d of %d pair-targets." % (passed, len(results)))
    if skipped:
        p("\nSkipped (a mesh not found; `scripts/fetch_meshes.sh DIR`, then `CLOUD_MESH_DIR=DIR`): %s." %
          ", ".join(skipped))
    p("\n## The readings side by side\n")
    p("IoU at the arrival frame / as a fraction of the ceiling, overshoot, momentum tail.\n")
    p("| pair | target | " + " | ".join(label for _, label in READINGS) + " |")
    p("|---|---|" + "---|" * len(READINGS))
    for (name, k), row in results.items():
        cells = []
        for reading, _ in READINGS:
            a = row.get(reading)
            cells.append("-" if a is None else "%.3f (%.2f), %.3f, %.1f%%" %
                         (a["iou"], a["iou"] / max(a["ceiling"], 1e-9), a["overshoot"], 100 * a["tail"]))
        p("| %s | %d | %s |" % (name, k, " | ".join(cells)))
    p("\nAll five criteria met, per reading: " + "; ".join(
        "%s %d of %d" % (reading, sum(1 for row in results.values() if reading in row and all(
            row[reading][c] for c in ("ok_iou", "ok_overshoot", "ok_tail", "ok_density", "ok_count"))),
            sum(1 for row in results.values() if reading in row)) for reading, _ in READINGS) + ".")
    p("\n## Previews\n")
    p("Front view, the target's silhouette in red, frames at quarters of the shot (defaults).\n")
    for path in scenes:
        name = os.path.splitext(os.path.basename(path))[0]
        if name not in skipped and os.path.exists(os.path.join("docs", "images", "arrival", name + ".png")):
            p("- %s\n\n  ![%s](images/arrival/%s.png)\n" % (name, name, name))


def main(argv):
    if len(argv) == 2 and argv[0] == "--check-meshes":
        return check_meshes(argv[1])
    if len(argv) == 3 and argv[0] == "--ceiling-scenes":
        ceiling_scenes(argv[1], argv[2])
        return 0
    if len(argv) >= 3 and argv[0] == "--report":
        report(argv[1], argv[2:])
        return 0
    print(__doc__, file=sys.stderr)
    return 2


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
