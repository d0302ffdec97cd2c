#!/usr/bin/env python3
"""Run one LIGGGHTS case and time it: wall and CPU (user+sys) time of the whole run
and of the measurement window only.

The input scripts print "MARK <name>" lines; this wrapper reads the screen output
line by line (the process runs under `stdbuf -oL`, so each line arrives when it is
printed) and at every MARK it samples the CPU time of the whole process tree from
/proc (the liggghts ranks, orted and mpirun, utime+stime).  The measurement window
is MARK measure_start .. MARK measure_end, i.e. it excludes insertion, settling and
warm-up.  /usr/bin/time -v is not used for the window because it can only time a
whole process; the whole-run totals (wall, CPU, max RSS) are also recorded here
from getrusage of the children.

Usage: run_case.py OUTDIR RANKS -- liggghts-arguments...
Writes OUTDIR/screen.txt and OUTDIR/timing.json.
"""
import json
import os
import re
import resource
import subprocess
import sys
import time

CLK = os.sysconf("SC_CLK_TCK")


def tree_cpu(root):
    """utime+stime (s) of root and all its live descendants."""
    parent = {}
    cpu = {}
    for d in os.listdir("/proc"):
        if not d.isdigit():
            continue
        try:
            with open(f"/proc/{d}/stat") as f:
                s = f.read()
        except OSError:
            continue
        rest = s[s.rindex(")") + 2:].split()
        pid = int(d)
        parent[pid] = int(rest[1])
        cpu[pid] = (int(rest[11]) + int(rest[12])) / CLK
    total = 0.0
    for pid in cpu:
        p = pid
        while p in parent and p != root and p > 1:
            p = parent[p]
        if p == root:
            total += cpu[pid]
    return total


def machine_busy():
    """Busy CPU seconds of the whole machine since boot (all cores, /proc/stat)."""
    with open("/proc/stat") as f:
        v = [int(x) for x in f.readline().split()[1:]]
    idle = v[3] + v[4]
    return (sum(v[:8]) - idle) / CLK


def main():
    out, ranks = sys.argv[1], int(sys.argv[2])
    args = sys.argv[sys.argv.index("--") + 1:]
    os.makedirs(out, exist_ok=True)
    cmd = ["stdbuf", "-oL", "liggghts"] + args
    if ranks > 1:
        cmd = ["mpirun", "--allow-run-as-root", "-np", str(ranks), "--bind-to", "none"] + cmd
    if os.environ.get("NICE"):
        # raised scheduling priority (root only) so that a short speed measurement is
        # not descheduled by other work on the machine; recorded in timing.json
        cmd = ["nice", "-n", os.environ["NICE"]] + cmd
    env = dict(os.environ, OMPI_MCA_rmaps_base_oversubscribe="1")
    t0 = time.monotonic()
    marks = {}
    loops = []  # (name of the last mark, wall, steps) for every "Loop time" line
    last_mark = None
    with open(os.path.join(out, "screen.txt"), "w") as scr:
        p = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                             text=True, bufsize=1, env=env)
        for line in p.stdout:
            scr.write(line)
            if line.startswith("MARK "):
                name = line.split()[1]
                marks[name] = {"wall": time.monotonic() - t0, "cpu": tree_cpu(p.pid),
                               "machine_busy": machine_busy(),
                               "loadavg": open("/proc/loadavg").read().split()[:3]}
                last_mark = name
                scr.flush()
            m = re.match(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms", line)
            if m:
                loops.append({"after_mark": last_mark, "loop_wall_s": float(m.group(1)),
                              "procs": int(m.group(2)), "steps": int(m.group(3)),
                              "atoms": int(m.group(4))})
        rc = p.wait()
    t_total = time.monotonic() - t0
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    res = {
        "command": cmd,
        "returncode": rc,
        "ranks": ranks,
        "nice": os.environ.get("NICE"),
        "total_wall_s": t_total,
        "total_cpu_s": ru.ru_utime + ru.ru_stime,
        "total_user_s": ru.ru_utime,
        "total_sys_s": ru.ru_stime,
        "max_rss_kb_one_process": ru.ru_maxrss,
        "marks": marks,
        "loops": loops,
        "loadavg_at_end": open("/proc/loadavg").read().split()[:3],
    }
    if "measure_start" in marks and "measure_end" in marks:
        a, b = marks["measure_start"], marks["measure_end"]
        meas = [lp for lp in loops if lp["after_mark"] == "measure_start"]
        res["window"] = {
            "wall_s": b["wall"] - a["wall"],
            "cpu_s": b["cpu"] - a["cpu"],
            # CPU used by everything else on the machine during the window (other
            # agents' compilers): a measure of the contention the run saw
            "other_processes_cpu_s": (b["machine_busy"] - a["machine_busy"]) - (b["cpu"] - a["cpu"]),
            "loop_wall_s": meas[-1]["loop_wall_s"] if meas else None,
            "steps": meas[-1]["steps"] if meas else None,
            "atoms": meas[-1]["atoms"] if meas else None,
        }
    with open(os.path.join(out, "timing.json"), "w") as f:
        json.dump(res, f, indent=1)
    sys.exit(rc)


if __name__ == "__main__":
    main()
