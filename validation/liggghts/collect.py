#!/usr/bin/env python3
"""Gather runs/*/summary.json into results.json (one entry per case, key fields first)."""
import glob
import json
import os
import shutil
import sys

runs, out = sys.argv[1], sys.argv[2]
KEYS = ["power_w", "torque_nm", "torque_std_nm", "torque_sem_nm", "shoulder_deg", "toe_deg",
        "shoulder_outer_monolayer_deg", "toe_outer_monolayer_deg",
        "balls", "dt_s", "simulated_s", "revolutions_measured", "steps", "wall_s", "loop_wall_s",
        "cpu_s", "particle_steps_per_s", "particle_steps_per_cpu_s", "ranks", "E_ball_pa",
        "E_wall_pa", "rolling_model", "lifters", "rpm", "charge_com_deg", "torque_gravity_moment_nm", "other_processes_cores", "loadavg_at_end"]
res = {}
if os.path.exists(out):
    res = json.load(open(out)).get("cases", {})
for p in sorted(glob.glob(os.path.join(runs, "*", "summary.json"))):
    s = json.load(open(p))
    entry = {k: s.get(k) for k in KEYS}
    entry["details"] = {k: v for k, v in s.items() if k not in KEYS}
    res[s["case"]] = entry
    # the 4 d near-shell occupancy profile, small, kept in git for comparison
    os.makedirs("profiles", exist_ok=True)
    shutil.copy(os.path.join(os.path.dirname(p), "outer_layer_profile.csv"),
                os.path.join("profiles", s["case"] + ".csv"))
doc = {
    "about": "LIGGGHTS 3.8.0 (Debian 3.8.0+repack1-9+b2) runs of the thesis laboratory mill; see README.md",
    "units": "SI; angles in degrees ccw from 3 o'clock seen from the front, drum turning clockwise",
    "speed_note": "particle_steps_per_s = balls*steps / LIGGGHTS loop wall time of the measurement window; "
                  "particle_steps_per_cpu_s uses user+sys CPU of all processes over the same window",
    "cases": res,
}
with open(out + ".tmp", "w") as f:
    json.dump(doc, f, indent=1)
os.replace(out + ".tmp", out)
print(f"{out}: {len(res)} cases")
