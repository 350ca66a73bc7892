"""A notebook session with strut_kf, cell by cell (``# %%`` cells run in Jupyter, VS Code or
as a plain script): read a run, fuse it, tune a machine, plot, and take it to pandas.

    python examples/analysis.py [RUN.mcap] [--out DIR] [--quick]

Without ``RUN.mcap`` it records a run of the digital twin first (``strut simulate`` does the
same from the shell). ``--quick`` keeps the tuning short (CI runs the example that way:
tests/test_examples.py). Figures are written to ``--out`` (default ``out/analysis``).
"""

# %% Setup
from __future__ import annotations

import argparse
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # no display needed; in Jupyter leave this out

import strut_kf  # noqa: E402
from strut_kf import plot  # noqa: E402

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("run", nargs="?", type=Path, help="an MCAP run file (default: simulate one)")
parser.add_argument("--out", type=Path, default=Path("out/analysis"))
parser.add_argument("--quick", action="store_true", help="a short tuning (for CI)")
args = parser.parse_args()
args.out.mkdir(parents=True, exist_ok=True)

# %% Read a run
# A run file as `strut simulate` or a recorder writes it. Here: 20 s of the paper's rig,
# its move repeated out and back (`duration_s`), written and read back like any recording.
if args.run is None:
    args.run = Path(tempfile.mkdtemp()) / "gao2007.mcap"
    strut_kf.write_run(args.run, strut_kf.simulate("gao2007", seed=3, duration_s=20.0))
run = strut_kf.read_run(args.run, allow_truncated=True)  # a recorder that died still reads
print(run)
print("accelerometer rate:", 1e9 / float((run.accel_t_ns[1:] - run.accel_t_ns[:-1]).mean()),
      "Hz; metadata keys:", len(run.metadata))
# help(strut_kf.fuse) shows every argument, its unit and the errors it raises.

# %% Fuse: the project's auto configuration (tuned on the run by likelihood), smoothed too
result = strut_kf.fuse(run, smooth=True)
print(result)
print("configuration:", result.report["config"], "| counters:", result.counters)
acc = strut_kf.evaluate(result, run)
smoothed = strut_kf.evaluate(result, run, smoothed=True)
print(strut_kf.format_table({"auto forward": acc, "auto smoothed": smoothed},
                            title="Accuracy against the laser (position) and the truth"))

# %% Tune a machine once on a calibration run with a laser reference, fuse later runs with it
config = strut_kf.tune(run, max_evaluations=40 if args.quick else 300, force=args.quick)
strut_kf.save_config(config, args.out / "machine.json")
tuned = strut_kf.fuse(run, config=args.out / "machine.json")
print("tuned on the reference: position σ",
      f"{strut_kf.evaluate(tuned, run)['position']['std'] * 1e6:.2f} µm",
      f"(calibration: {config['calibration']['method']}, "
      f"{config['calibration']['evaluations']} passes)")

# %% Plot: Fig. 6 with the error band, the error histograms, Allan deviation at rest
plot.fig6(run, result, path=args.out / "fig6.png")
plot.error_histograms(run, result, path=args.out / "errors.png")
at_rest = strut_kf.simulate("gao2007", seed=3, settle_time_s=30.0)
plot.allan(at_rest, path=args.out / "allan.png")
terms = strut_kf.allan_analysis(at_rest.accel_mps2, 1000.0)["terms"]
print("velocity random walk:", terms["velocity_random_walk"])

# %% pandas: the estimates and every stream as DataFrames (timedelta index from the start)
df = result.to_pandas()
print(df[["position_m", "sigma_position_m"]].describe().T)
frames = run.to_pandas()
ten_ms = frames["accel"]["accel_mps2"].resample("10ms").mean()
print("accelerometer in 10 ms means:", ten_ms.size, "rows; start",
      frames["accel"].attrs["start_ns"], "ns")
assert strut_kf.Run.from_pandas(frames) == run  # and back, exactly what a run file stores

for name in ("fig6.png", "errors.png", "allan.png", "machine.json"):
    print("wrote", args.out / name)
