#!/usr/bin/env python3
"""Optional figures (needs matplotlib): a front-view snapshot of each case with the
shoulder/toe rays, and the outer-layer occupancy profiles.

Usage: plot.py RUNSDIR OUTDIR   (reads RUNSDIR/*/summary.json, dump/, outer_layer_profile.csv)
"""
import glob
import json
import math
import os
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from post import R, read_dump  # noqa: E402


def main():
    runs, out = sys.argv[1], sys.argv[2]
    os.makedirs(out, exist_ok=True)
    cases = [json.load(open(p)) for p in sorted(glob.glob(os.path.join(runs, "*", "summary.json")))]
    # the speed-tuning runs repeat variant A; leave them out of the figures
    cases = [s for s in cases if not s["case"].startswith(("tune_", "prio_"))]
    fig, ax = plt.subplots(figsize=(8, 4.5))
    for s in cases:
        prof = os.path.join(runs, s["case"], "outer_layer_profile.csv")
        th, f = [], []
        for line in open(prof).read().split("\n")[1:]:
            if line:
                a, _, c = line.split(",")
                th.append(int(a) + 0.5)
                f.append(float(c))
        ax.plot(th, f, label=s["case"], lw=1)
    ax.axhline(0.5, color="k", lw=0.5)
    ax.set_xlabel("theta (deg, ccw from 3 o'clock, front view)")
    ax.set_ylabel("occupancy of the outer layer / plateau")
    ax.set_xlim(60, 360)
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(os.path.join(out, "outer_layer_profiles.png"), dpi=110)
    plt.close(fig)
    for s in cases:
        files = sorted(glob.glob(os.path.join(runs, s["case"], "dump", "pos.*.txt")))
        if not files:
            continue
        _, pts = read_dump(files[len(files) // 2])
        fig, ax = plt.subplots(figsize=(5, 5))
        ax.add_patch(plt.Circle((0, 0), R, fill=False))
        ax.scatter([p[0] for p in pts], [p[1] for p in pts], s=2)
        for key, col in (("shoulder_deg", "r"), ("toe_deg", "g")):
            a = s.get(key)
            if a is not None:
                t = math.radians(a)
                ax.plot([0, R * math.cos(t)], [0, R * math.sin(t)], col, label=f"{key} {a:.1f}")
        ax.set_aspect("equal")
        ax.set_xlim(-0.19, 0.19)
        ax.set_ylim(-0.19, 0.19)
        ax.set_title(f"{s['case']} (front view, drum clockwise)", fontsize=9)
        ax.legend(fontsize=7, loc="upper right")
        fig.tight_layout()
        fig.savefig(os.path.join(out, f"snapshot_{s['case']}.png"), dpi=90)
        plt.close(fig)


if __name__ == "__main__":
    main()
