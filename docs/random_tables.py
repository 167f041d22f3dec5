#!/usr/bin/env python3
"""Random tables nobody tuned for, as the README's "Random tables (session 29)" drew them.

Each seed draws twelve scene keys at once (log-uniform, absolute ranges), a specimen and
one of the six shared records, and runs `bench run RECORD --specimen S --duration D
--json` with each controller / compensation asked for, one JSON line per table:

    python3 docs/random_tables.py --bench target/release/bench 101 102 103
    python3 docs/random_tables.py --run attc --run flow,dp 108
    python3 docs/random_tables.py --print 108      # the table's --set arguments only

The records are read from $SHAKEBENCH_RECORDS (e.g. ../shared/records).
"""

import argparse
import json
import math
import os
import random
import subprocess
import sys
import tempfile

RECORDS = [
    "RSN1106_KOBE_KJM000",
    "RSN1106_KOBE_KJM090",
    "KOBE_NIS090",
    "RSN753_LOMAP_CLS000",
    "RSN753_LOMAP_CLS090",
    "RSN787_LOMAP_SLC360",
]

RUNS = {
    "attc": ["--controller", "attc"],
    "dfcs": ["--controller", "dfcs"],
    "flow": ["--compensation", "flow"],
    "flow,dp": ["--compensation", "flow,dp"],
    "flow,friction": ["--compensation", "flow,friction"],
}


def log_uniform(r, lo, hi):
    return math.exp(r.uniform(math.log(lo), math.log(hi)))


def draw(seed):
    """(scene keys, specimen, record) of table `seed`; the oil volume is 1.1–3 × 2·A·stroke."""
    r = random.Random(seed)
    p = {}
    p["table_mass_kg"] = log_uniform(r, 300, 2000)
    p["piston_area_m2"] = log_uniform(r, 0.7e-3, 2.5e-3)
    p["stroke_m"] = log_uniform(r, 0.03, 0.15)
    p["chamber_volume_m3"] = 2 * p["piston_area_m2"] * p["stroke_m"] * log_uniform(r, 1.1, 3.0)
    p["bulk_modulus_pa"] = log_uniform(r, 4e8, 1.4e9)
    p["valve_gain_m3_per_s_per_v"] = log_uniform(r, 0.6e-4, 3e-4)
    p["supply_pressure_pa"] = log_uniform(r, 1.4e7, 2.8e7)
    p["valve_time_constant_s"] = log_uniform(r, 0.002, 0.010)
    p["valve_dead_time_s"] = log_uniform(r, 0.002, 0.010)
    p["rated_velocity_m_per_s"] = log_uniform(r, 0.3, 1.0)
    p["guide_friction_coefficient"] = log_uniform(r, 0.001, 0.008)
    p["base_stiffness_n_per_m"] = log_uniform(r, 5e7, 4e8)
    specimen = r.choice(["bare", "1story", "3story"])
    record = r.choice(RECORDS)
    return p, specimen, record


def set_args(p):
    out = []
    for k, v in p.items():
        out += ["--set", f"{k}={v:.4g}"]
    return out


def run(bench, seed, runs, duration):
    p, specimen, record = draw(seed)
    row = {"seed": seed, "specimen": specimen, "record": record, "set": set_args(p)}
    with tempfile.TemporaryDirectory() as tmp:
        for name in runs:
            cmd = [bench, "run", record, "--specimen", specimen, "--duration", str(duration),
                   "--json", "--out", os.path.join(tmp, "run.h5"), "--overwrite"]
            cmd += RUNS[name] + row["set"]
            pr = subprocess.run(cmd, capture_output=True, text=True)
            if pr.returncode != 0:
                row[name] = {"exit": pr.returncode, "error": pr.stderr.strip()[-400:]}
                continue
            d = json.loads(pr.stdout)
            m = d["metrics"]
            row[name] = {
                "j2_pct": m["j2_nrmse_pct"],
                "j2_true_pct": m["j2_nrmse_true_pct"],
                "bands_pct": m["j2_band_pct"],
                "notes": d.get("design_notes", []),
                "dp_noise": d.get("dp_noise"),
            }
    return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("seeds", nargs="+", type=int)
    ap.add_argument("--bench", default="target/release/bench")
    ap.add_argument("--run", action="append", choices=list(RUNS),
                    help="a run to make on each table (repeatable; default: all)")
    ap.add_argument("--duration", type=float, default=40.0)
    ap.add_argument("--print", action="store_true", help="print each table's arguments only")
    a = ap.parse_args()
    names = a.run or list(RUNS)
    for s in a.seeds:
        if a.print:
            p, specimen, record = draw(s)
            print(record, "--specimen", specimen, " ".join(set_args(p)))
        else:
            print(json.dumps(run(a.bench, s, names, a.duration)), flush=True)


if __name__ == "__main__":
    main()
