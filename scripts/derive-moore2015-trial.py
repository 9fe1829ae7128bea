#!/usr/bin/env python3
"""Derives data/gait/trials/moore2015_subject15_treadmill_0p8ms_timeseries.csv from the full
hold-out file (25 columns, 2.7 MB) by keeping the columns the project uses and adding
`left_cop_along_foot_m` (see the sidecar). Standard library only.

usage: scripts/derive-moore2015-trial.py SOURCE.csv OUT.csv
"""
import csv
import math
import sys

KEEP = [
    "segment",
    "time_s",
    "left_grf_vertical_N",
    "right_grf_vertical_N",
    "left_knee_angle_rad",
    "right_knee_angle_rad",
    "left_ankle_angle_rad",
    "right_ankle_angle_rad",
    "left_ankle_moment_Nm",
    "right_ankle_moment_Nm",
    "left_cop_fore_aft_m",
    "belt_speed_m_per_s",
]
# Where the CoP along the foot starts at the stance's first valid CoP, m from the heel.
COP_START_M = 0.020


def main(src, out):
    with open(src, newline="") as f:
        rows = list(csv.DictReader(f))
    with open(out, "w", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(KEEP + ["left_cop_along_foot_m"])
        seg = None
        cop0 = None  # lab CoP at the stance's first valid CoP, m
        travel = 0.0  # belt travel since then, m
        t_prev = None
        for r in rows:
            t = float(r["time_s"])
            if r["segment"] != seg:
                seg, cop0, travel, t_prev = r["segment"], None, 0.0, None
            cop = float(r["left_cop_fore_aft_m"])
            v = float(r["belt_speed_m_per_s"])
            if math.isnan(cop):
                cop0 = None
                along = "NaN"
            else:
                if cop0 is None:
                    cop0, travel = cop, 0.0
                else:
                    travel += v * (t - t_prev)
                along = repr(round(COP_START_M + (cop - cop0) + travel, 6))
            t_prev = t
            w.writerow([r[k] for k in KEEP] + [along])


if __name__ == "__main__":
    if len(sys.argv) != 3:
        sys.exit(__doc__)
    main(sys.argv[1], sys.argv[2])
