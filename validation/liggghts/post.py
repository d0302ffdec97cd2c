#!/usr/bin/env python3
"""Post-process one LIGGGHTS mill case into torque, power, shoulder and toe.

Inputs in CASEDIR (written by in.mill / in.mill_stiff and run_case.py):
  torque.dat   fix ave/time output: step, T_z total, shell, end walls, lifters;
               T_z = torque of the balls on the drum about +z (N m), each row the
               mean over a 5 ms window of per-step values
  dump/pos.*.txt  positions/velocities every 20 ms of the measurement window
  timing.json  wall and CPU time of the measurement window

Conventions (front view from +z: x right = 3 o'clock, y up; the drum turns
clockwise, angular velocity omega_z = -w, so the charge rises on the left):
  torque_nm  = mean of T_z over the measurement window (positive: the charge resists
               the rotation; the drive supplies the opposite torque)
  power_w    = torque_nm * w,  w = 2 pi rpm / 60   (= -T . omega)
  angles     theta = atan2(y, x) in degrees, 0..360, counter-clockwise from 3 o'clock
             as seen from the front (so 90 = 12 o'clock, 180 = 9 o'clock, 270 = 6).

Shoulder and toe (the definition another DEM must copy):
  1. near-shell layer: balls whose centre is within 4 ball diameters of the shell,
     r >= R - 4 d  (R = 0.175 m, d = 0.01215 m; r measured from the drum axis);
  2. histogram theta of those balls in 1-degree bins, summed over all dumps of the
     measurement window (every 20 ms);
  3. plateau = mean bin count over 210..270 deg (inside the body of the charge);
     occupancy f(theta) = count / plateau;
  4. shoulder = scanning from 240 deg towards smaller angles (up the rising left side),
     the first angle where f falls below 0.5 (linear interpolation between bin centres);
     toe = scanning from 240 deg towards larger angles (past 6 o'clock towards the
     lower right), the first angle where f falls below 0.5.
  Since the body of the charge fills the 4 d layer, f = 0.5 is where the bed next to
  the shell is about 2 balls deep: the shoulder is where the bulk of the charge leaves
  the shell and the toe where it meets it.  A single layer of balls carried higher up
  (in the lifter pockets of variant A, f ~ 0.25 here) is deliberately not counted:
  with a 2 d layer such a monolayer sits at f ~ 0.5 and makes the crossing arbitrary.
  The same profile with 1 d..5 d layers and thresholds 0.25/0.5/0.75 is reported as
  angle_sensitivity; depth1d_thr0.5 is where the outermost monolayer leaves the shell.

Usage: post.py CASEDIR RPM [--lifters 0|1]   (writes CASEDIR/summary.json and
       CASEDIR/outer_layer_profile.csv)
"""
import glob
import json
import math
import os
import statistics
import sys

R = 0.175
D_BALL = 0.01215
LAYER_D = 4  # depth of the near-shell layer, in ball diameters


def read_torque(path):
    rows = []
    with open(path) as f:
        for line in f:
            if line.startswith("#") or not line.strip():
                continue
            v = [float(x) for x in line.split()]
            rows.append(v)
    return rows


def read_dump(path):
    with open(path) as f:
        lines = f.read().split("\n")
    step = int(lines[1])
    i = next(k for k, ln in enumerate(lines) if ln.startswith("ITEM: ATOMS"))
    cols = lines[i].split()[2:]
    ix, iy = cols.index("x"), cols.index("y")
    pts = []
    for ln in lines[i + 1:]:
        if ln.strip():
            p = ln.split()
            pts.append((float(p[ix]), float(p[iy])))
    return step, pts


def crossing(f, start, direction, thr):
    """First angle from bin `start` going in `direction` (+1/-1) where f < thr."""
    prev_t, prev_f = start + 0.5, f[start % 360]
    for k in range(1, 360):
        b = (start + direction * k) % 360
        t = start + direction * k + 0.5
        if f[b] < thr:
            if prev_f == f[b]:
                return t % 360
            # linear interpolation between bin centres
            x = prev_t + (t - prev_t) * (prev_f - thr) / (prev_f - f[b])
            return x % 360
        prev_t, prev_f = t, f[b]
    return None


def angles(dumps, depth, thr):
    counts = [0] * 360
    for _, pts in dumps:
        for x, y in pts:
            r = math.hypot(x, y)
            if r >= R - depth:
                th = math.degrees(math.atan2(y, x)) % 360.0
                counts[int(th) % 360] += 1
    plateau = statistics.mean(counts[210:270])
    f = [c / plateau for c in counts]
    return crossing(f, 240, -1, thr), crossing(f, 240, +1, thr), f, counts


def main():
    case, rpm = sys.argv[1], float(sys.argv[2])
    w = 2 * math.pi * rpm / 60.0
    rows = read_torque(os.path.join(case, "torque.dat"))
    steps = [r[0] for r in rows]
    tz = [r[1] for r in rows]
    parts = {"shell": [r[2] for r in rows], "end_walls": [r[3] for r in rows],
             "lifters": [r[4] for r in rows]}
    timing = json.load(open(os.path.join(case, "timing.json")))
    params = json.load(open(os.path.join(case, "params.json")))
    dt = params.get("dt_measure_s", params["dt_s"])  # the stiff case changes dt
    t_meas = (steps[-1] - steps[0] + (steps[1] - steps[0])) * dt if len(steps) > 1 else 0.0
    period = 60.0 / rpm
    # per-revolution means (complete revolutions only)
    t0 = (steps[0] - (steps[1] - steps[0])) * dt
    per_rev = {}
    for s, v in zip(steps, tz):
        k = int(((s * dt) - t0) / period - 1e-9)
        per_rev.setdefault(k, []).append(v)
    n_per = max(len(v) for v in per_rev.values())
    rev_means = [statistics.mean(v) for k, v in sorted(per_rev.items()) if len(v) >= 0.95 * n_per]
    # quarter-revolution means (for short windows; neighbouring quarters are correlated)
    per_q = {}
    for s_, v in zip(steps, tz):
        k = int(((s_ * dt) - t0) / (period / 4) - 1e-9)
        per_q.setdefault(k, []).append(v)
    nq = max(len(v) for v in per_q.values())
    q_means = [statistics.mean(v) for k, v in sorted(per_q.items()) if len(v) >= 0.95 * nq]
    T = statistics.mean(tz)
    res = {
        "torque_nm": T,
        "torque_std_nm": statistics.pstdev(tz),
        "torque_std_note": "standard deviation of the 5 ms window means of T_z",
        "torque_per_rev_nm": rev_means,
        "torque_quarter_rev_nm": q_means,
        "torque_sem_nm": (statistics.stdev(rev_means) / math.sqrt(len(rev_means))
                          if len(rev_means) >= 3 else
                          statistics.stdev(q_means) / math.sqrt(len(q_means))),
        "torque_sem_note": ("standard error of the per-revolution means" if len(rev_means) >= 3 else
                            "standard error of quarter-revolution means (fewer than 3 revolutions)"),
        "torque_parts_nm": {k: statistics.mean(v) for k, v in parts.items()},
        "power_w": T * w,
        "omega_rad_s": w,
        "rpm": rpm,
        "simulated_s": t_meas,
        "revolutions_measured": t_meas / period,
    }
    files = sorted(glob.glob(os.path.join(case, "dump", "pos.*.txt")))
    dumps = [read_dump(p) for p in files]
    sh, toe, f, counts = angles(dumps, LAYER_D * D_BALL, 0.5)
    res["shoulder_deg"], res["toe_deg"] = sh, toe
    res["n_dumps"] = len(dumps)
    sens = {}
    for depth_d in (1, 2, 3, 4, 5):
        for thr in (0.25, 0.5, 0.75):
            s2, t2, _, _ = angles(dumps, depth_d * D_BALL, thr)
            sens[f"depth{depth_d}d_thr{thr}"] = {"shoulder_deg": s2, "toe_deg": t2}
    res["angle_sensitivity"] = sens
    # mean occupancy over 115..145 deg: balls carried above the body of the charge
    # (a monolayer in the lifter pockets of variant A)
    res["occupancy_115_145"] = statistics.mean(f[115:145])
    res["shoulder_outer_monolayer_deg"] = sens["depth1d_thr0.5"]["shoulder_deg"]
    res["toe_outer_monolayer_deg"] = sens["depth1d_thr0.5"]["toe_deg"]
    res["shoulder_toe_definition"] = ("layer r >= R - 4 d, 1 deg bins summed over dumps every 20 ms, "
                                      "plateau = mean over 210-270 deg, f = 0.5 crossings scanning "
                                      "from 240 deg down (shoulder) and up (toe)")
    # centre of mass of the charge (angle ccw from 3 o'clock, radius)
    cx = statistics.mean(x for _, pts in dumps for x, _ in pts)
    cy = statistics.mean(y for _, pts in dumps for _, y in pts)
    res["charge_com_deg"] = math.degrees(math.atan2(cy, cx)) % 360
    res["charge_com_r_m"] = math.hypot(cx, cy)
    # independent check of the torque: in steady state the drum must hold up the
    # gravity moment of the charge about the axis, M g (-x_com) (flying balls included)
    m_ball = 7800.0 * math.pi / 6 * D_BALL ** 3
    res["torque_gravity_moment_nm"] = -len(dumps[0][1]) * m_ball * 9.81 * cx
    res["balls"] = len(dumps[0][1]) if dumps else None
    with open(os.path.join(case, "outer_layer_profile.csv"), "w") as fo:
        # the 4 d layer profile used for the angles
        fo.write("theta_deg_bin_start,count,occupancy\n")
        for b in range(360):
            fo.write(f"{b},{counts[b]},{f[b]:.4f}\n")
    win = timing.get("window", {})
    res["wall_s"] = win.get("wall_s")
    res["loop_wall_s"] = win.get("loop_wall_s")
    res["cpu_s"] = win.get("cpu_s")
    res["steps"] = win.get("steps")
    res["ranks"] = timing["ranks"]
    if win.get("steps"):
        n = win["atoms"] * win["steps"]
        res["particle_steps_per_s"] = n / win["loop_wall_s"]
        res["particle_steps_per_cpu_s"] = n / win["cpu_s"] if win["cpu_s"] else None
    res["loadavg_at_end"] = timing.get("loadavg_at_end")
    # the CPU window is taken at the MARK lines; it is trustworthy when the MARK-based
    # wall time agrees with LIGGGHTS' own loop time (screen output not held back)
    if win.get("wall_s") and win.get("loop_wall_s"):
        res["cpu_window_consistent"] = abs(win["wall_s"] - win["loop_wall_s"]) < 0.02 * win["loop_wall_s"] + 0.5
    res["other_processes_cpu_s"] = win.get("other_processes_cpu_s")
    if win.get("wall_s"):
        # mean number of cores busy with other work during the window (of 2)
        res["other_processes_cores"] = win.get("other_processes_cpu_s", 0) / win["wall_s"]
    res.update({k: v for k, v in params.items() if k not in res})
    res["dt_s"] = dt  # the time step of the measurement window
    with open(os.path.join(case, "summary.json"), "w") as fo:
        json.dump(res, fo, indent=1)
    print(json.dumps({k: res[k] for k in ("power_w", "torque_nm", "torque_std_nm", "shoulder_deg",
                                          "toe_deg", "particle_steps_per_s")}, indent=None))


if __name__ == "__main__":
    main()
