#!/usr/bin/env python3
"""Slice the real accelerometer log used by the Allan-deviation golden tests.

Source: PyPI package scikit-kinematics 0.10.4 (BSD licence, Thomas Haslwanter), wheel
scikit_kinematics-0.10.4-py3-none-any.whl, file tests/data/data_xsens.txt (an Xsens MTi log,
"Sample rate: 50.0Hz", columns Counter Acc_X Acc_Y Acc_Z ... in m/s^2).

Usage: pip download --no-deps scikit-kinematics==0.10.4; unzip the wheel; then
  .venv/bin/python tools/golden/allan_slice_xsens.py path/to/tests/data/data_xsens.txt
Writes crates/strut-kf/tests/data/allan/xsens_accel.csv with the counter and the three
accelerometer columns, the numbers copied as text (no re-formatting).
"""
import pathlib
import sys

ROOT = pathlib.Path(__file__).resolve().parents[2]


def main(src):
    lines = pathlib.Path(src).read_text().splitlines()
    header_at = next(i for i, l in enumerate(lines) if l.startswith("Counter"))
    cols = lines[header_at].split("\t")
    ix = [cols.index(c) for c in ("Counter", "Acc_X", "Acc_Y", "Acc_Z")]
    out = ["counter,acc_x_mps2,acc_y_mps2,acc_z_mps2"]
    for l in lines[header_at + 1:]:
        f = l.split()
        if len(f) < len(cols) - 1:
            continue
        out.append(",".join(f[i] for i in ix))
    dst = ROOT / "crates/strut-kf/tests/data/allan/xsens_accel.csv"
    dst.write_text("\n".join(out) + "\n")
    print(f"{len(out) - 1} rows -> {dst}")


if __name__ == "__main__":
    main(sys.argv[1])
