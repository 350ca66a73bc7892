#!/usr/bin/env python3
"""Writes the CSV test files of strut-io's importer (crates/strut-io/tests/data/csv/).

    python3 tools/csv_fixtures/generate.py [OUT_DIR]

- klipper_adxl345.csv  as Klipper's ACCELEROMETER_MEASURE writes it: `#time,accel_x,accel_y,accel_z`,
                       3200 Hz, time in s on the printer's clock, acceleration in mm/s^2 ("%.6f"),
                       the printer at rest (gravity on z).
- encoder_mm.csv       an encoder log of the same clock at 500 Hz: `time,position` in mm.
- daq_odd.csv          the odd cases real DAQ files have, each once: a UTF-8 byte-order mark,
                       CRLF line ends, a header with spaces and capitals (` Time , Accel , Position `),
                       empty position cells (the encoder logged at a fifth of the rate), a NaN and an
                       `inf` acceleration, one row out of order, a duplicate time, a blank line.
- daq_text.csv         a column of text where numbers belong (line 4, column accel).
- daq_counts.csv       time in ms, acceleration in g, position in encoder counts.
- daq_iso.csv          ISO 8601 times.
It also writes them (the first 2 kB of each) as the seeds of the csv_import fuzz target
(fuzz/seeds/csv_import/). Deterministic (fixed seed).
"""

import random
import sys
from pathlib import Path


def main() -> None:
    root = Path(__file__).resolve().parents[2]
    out = Path(sys.argv[1]) if len(sys.argv) > 1 else root / "crates/strut-io/tests/data/csv"
    out.mkdir(parents=True, exist_ok=True)
    rng = random.Random(18)

    t0 = 1234.5
    rows = ["#time,accel_x,accel_y,accel_z"]
    for i in range(320):
        t = t0 + i / 3200.0
        rows.append(
            "%.6f,%.6f,%.6f,%.6f"
            % (t, rng.gauss(0, 300.0), rng.gauss(0, 300.0), 9806.65 + rng.gauss(0, 300.0))
        )
    (out / "klipper_adxl345.csv").write_text("\n".join(rows) + "\n")

    rows = ["time,position"]
    for i in range(50):
        t = t0 - 0.001 + i / 500.0
        rows.append("%.6f,%.4f" % (t, 12.5 + 0.001 * (i % 3)))
    (out / "encoder_mm.csv").write_text("\n".join(rows) + "\n")

    lines = [" Time , Accel , Position "]
    for i in range(20):
        t = i * 0.001
        a = "%.4f" % (0.1 * i)
        p = "%.6f" % (1e-3 * i) if i % 5 == 0 else ""
        if i == 7:
            a = "NaN"
        if i == 8:
            a = "inf"
        lines.append("%.3f,%s,%s" % (t, a, p))
        if i == 12:
            lines.append("0.010,9.9,")  # out of order: earlier than 0.012
        if i == 15:
            lines.append("0.015,1.55,")  # the same time again
            lines.append("")
    (out / "daq_odd.csv").write_bytes(b"\xef\xbb\xbf" + ("\r\n".join(lines) + "\r\n").encode())

    (out / "daq_text.csv").write_text(
        "time,accel\n0.000,0.1\n0.001,0.2\n0.002,n/a\n0.003,0.4\n"
    )

    rows = ["t_ms;a_g;count"]
    for i in range(10):
        rows.append("%d;%.5f;%d" % (i, 0.001 * i, 100 + i))
    (out / "daq_counts.csv").write_text("\n".join(rows) + "\n")

    (out / "daq_iso.csv").write_text(
        "time,accel\n"
        "2024-05-01T12:00:00.000Z,0.5\n"
        "2024-05-01T12:00:00.001Z,0.6\n"
        "2024-05-01T14:00:00.002+02:00,0.7\n"
    )
    for p in sorted(out.iterdir()):
        print(f"{p.name}: {p.stat().st_size} bytes")
    # The seeds of the csv_import fuzz target: the same files (the Klipper one cut short).
    seeds = root / "fuzz/seeds/csv_import"
    seeds.mkdir(parents=True, exist_ok=True)
    for p in sorted(out.iterdir()):
        data = p.read_bytes()
        (seeds / p.name).write_bytes(data[:2048])


if __name__ == "__main__":
    main()
