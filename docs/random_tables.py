#!/usr/bin/env python3
"""Random tables nobody tuned for, as the README's "Random tables (session 29)" drew them.

Each seed draws twelve scene keys at once (log-uniform, absolute ranges), a specimen and
one of the six shared records, and runs `bench run RECORD --specimen S --duration D
--json` with each controller / compensation asked for, one JSON line per table:

    python3 docs/random_tables.py --bench target/release/bench 101 102 103
    python3 docs/random_tables.py --run attc --run flow,dp 108
    python3 docs/random_tables.py --print 108      # the table's --set arguments only
    python3 docs/random_tables.py --specimens --run attc --run dfcs 151 152   # session 34
    python3 docs/random_tables.py --sensors --run attc --run dfcs 1 2          # session 34

`--specimens` puts a random shear building (1–5 stories, its own masses, stiffnesses and
dampers, written to a temporary specimen file) on each table instead of the drawn
specimen; `--sensors` keeps the shipped table and draws its LVDT and accelerometer noise,
ADC, control rate, valve model, sensor delay, base mass and guide viscosity instead.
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
    "flow,dp,friction": ["--compensation", "flow,dp,friction"],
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


def draw_specimen(seed):
    """A random shear building for table `seed` (session 34): the lines of a specimen file."""
    r = random.Random(seed * 7919)
    n = r.randint(1, 5)
    m = [log_uniform(r, 30, 400 / n * 1.5) for _ in range(n)]
    f1 = log_uniform(r, 1.5, 15)
    zeta = log_uniform(r, 0.005, 0.05)
    mt = sum(m)
    k = [mt * (2 * math.pi * f1) ** 2 * log_uniform(r, 0.7, 1.5) * n for _ in range(n)]
    c = [2 * zeta * kk / (2 * math.pi * f1) for kk in k]
    return (f'name = "rand{seed}"\ndescription = "random"\n'
            f"story_mass_kg = {m}\nstory_stiffness_n_per_m = {k}\n"
            f"story_damping_ns_per_m = {c}\nstory_height_m = 0.6\n")


def draw_sensors(seed):
    """(scene keys, specimen, record) of session 34's sensor draw `seed` on the shipped table."""
    r = random.Random(seed * 104729)
    s = {"control_rate_hz": r.choice([1000, 2000, 2048, 4096, 5000, 8192])}
    if r.random() < 0.5:
        s["valve_model"] = "second_order"
        s["valve_natural_frequency_hz"] = round(log_uniform(r, 30, 200), 1)
        s["valve_damping_ratio"] = round(r.uniform(0.4, 1.0), 2)
    s["sensor_delay_samples"] = r.choice([0, 1, 2, 4])
    s["adc_bits"] = r.choice([12, 14, 16, 18, 24])
    s["lvdt_noise_m"] = "%.3g" % log_uniform(r, 1e-6, 5e-5)
    s["accelerometer_noise_m_per_s2"] = "%.3g" % log_uniform(r, 0.002, 0.05)
    s["base_mass_kg"] = "%.4g" % log_uniform(r, 500, 10000)
    s["guide_viscous_ns_per_m"] = "%.4g" % log_uniform(r, 10, 2000)
    return s, r.choice(["bare", "1story", "3story"]), r.choice(RECORDS)


def run(bench, seed, runs, duration, kind="tables"):
    if kind == "sensors":
        s, specimen, record = draw_sensors(seed)
        args = [a for k, v in s.items() for a in ("--set", f"{k}={v}")]
    else:
        p, specimen, record = draw(seed)
        args = set_args(p)
    row = {"seed": seed, "specimen": specimen, "record": record, "set": args}
    with tempfile.TemporaryDirectory() as tmp:
        if kind == "specimens":
            specimen = os.path.join(tmp, f"rand{seed}.toml")
            with open(specimen, "w") as f:
                f.write(draw_specimen(seed))
            row["specimen"] = f"rand{seed}"
        for name in runs:
            cmd = [bench, "run", record, "--specimen", specimen, "--duration", str(duration),
                   "--json", "--out", os.path.join(tmp, "run.h5"), "--overwrite"]
            cmd += RUNS[name] + args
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
    ap.add_argument("--specimens", action="store_true",
                    help="a random shear building on each table (session 34)")
    ap.add_argument("--sensors", action="store_true",
                    help="the shipped table with its sensors, rate and valve drawn (session 34)")
    a = ap.parse_args()
    kind = "sensors" if a.sensors else "specimens" if a.specimens else "tables"
    names = a.run or list(RUNS)
    for s in a.seeds:
        if a.print and kind == "sensors":
            keys, specimen, record = draw_sensors(s)
            sets = " ".join(f"--set {k}={v}" for k, v in keys.items())
            print(record, "--specimen", specimen, sets)
        elif a.print:
            p, specimen, record = draw(s)
            tail = "(a random building: see --specimens)" if kind == "specimens" else ""
            print(record, "--specimen", specimen, " ".join(set_args(p)), tail)
        else:
            print(json.dumps(run(a.bench, s, names, a.duration, kind)), flush=True)


if __name__ == "__main__":
    main()
