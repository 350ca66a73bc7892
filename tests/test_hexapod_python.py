"""The hexapod machine from Python (issue 17, "Python"): `read_run` of a hexapod file gives a
`HexapodRun`, `calibrate_hexapod` / `fuse_hexapod` run what `strut hexapod-calibrate` and
`strut fuse HEX.mcap --config DIR` run, and `strut_kf.plot.pose_error` draws the tool-point
error. One simulated run (`strut simulate --preset hexapod-gough`, the CLI's twin) serves every
test; the legs are calibrated on it with a short search."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
import pytest

import strut_kf
from strut_kf import plot
from test_parity import strut

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("hexapod_py")
    strut("simulate", "--preset", "hexapod-gough", "--seed", "4", "-o", str(d / "hex.mcap"))
    strut("simulate", "--preset", "gao2007", "--seed", "1", "-o", str(d / "strut.mcap"))
    return {"dir": d, "hex": d / "hex.mcap", "strut": d / "strut.mcap"}


@pytest.fixture(scope="module")
def run(files: dict[str, Path]) -> strut_kf.HexapodRun:
    r = strut_kf.read_run(files["hex"])
    assert isinstance(r, strut_kf.HexapodRun)
    return r


@pytest.fixture(scope="module")
def configs(run: strut_kf.HexapodRun) -> list[dict[str, Any]]:
    seen: list[tuple[int, int]] = []
    out = strut_kf.calibrate_hexapod(run, max_evaluations=20,
                                     progress=lambda d, t: seen.append((d, t)))
    # progress= (issue 21): the six legs' passes as one bar, ending once at (total, total).
    total = seen[-1][1]
    assert len(seen) > 6 * 10 and seen[-1] == (total, total)
    dones = [d for d, _ in seen[:-1]]
    assert dones == sorted(dones) and max(dones) < total
    return out


@pytest.fixture(scope="module")
def fused(run: strut_kf.HexapodRun, configs: list[dict[str, Any]]) -> dict[str, Any]:
    return strut_kf.fuse_hexapod(run, configs)


def test_read_run_gives_six_legs_geometry_tracker_and_truth(run: strut_kf.HexapodRun,
                                                            files: dict[str, Path]) -> None:
    legs = run.legs
    assert [leg.strut for leg in legs] == [f"leg{i}" for i in range(1, 7)]
    assert all(isinstance(leg, strut_kf.Run) for leg in legs)
    g = run.geometry
    assert g["base_m"].shape == (6, 3) and g["platform_m"].shape == (6, 3)
    assert g["home_length_m"].shape == (6,) and g["tool_offset_m"].shape == (3,)
    kin = run.kinematics
    assert isinstance(kin, strut_kf.Hexapod)
    np.testing.assert_array_equal(kin.base_joints_m, g["base_m"])
    # The home pose's IK gives the home lengths the file states.
    lengths = kin.leg_lengths(g["home_position_m"][None, :], g["home_quat_xyzw"][None, :])
    np.testing.assert_allclose(lengths[0], g["home_length_m"], atol=1e-9)
    for stream in (run.tracker, run.truth):
        assert stream is not None
        n = stream["t_ns"].shape[0]
        assert n > 0 and stream["t_ns"].dtype == np.int64
        assert np.all(np.diff(stream["t_ns"]) > 0)
        assert stream["position_m"].shape == (n, 3) and stream["quat_xyzw"].shape == (n, 4)
        np.testing.assert_allclose(np.linalg.norm(stream["quat_xyzw"], axis=1), 1.0, atol=1e-9)
    # The same as read_hexapod_run, and a named leg still reads as one strut.
    again = strut_kf.read_hexapod_run(files["hex"])
    np.testing.assert_array_equal(again.legs[2].encoder_position_m, legs[2].encoder_position_m)
    leg3 = strut_kf.read_run(files["hex"], strut="leg3")
    assert isinstance(leg3, strut_kf.Run) and leg3 == legs[2]
    # A strut file still reads as a Run.
    assert isinstance(strut_kf.read_run(files["strut"]), strut_kf.Run)


def test_fuse_shapes_dtypes_and_fused_beats_encoder_only(fused: dict[str, Any]) -> None:
    n = fused["t_ns"].shape[0]
    assert n > 0 and fused["t_ns"].dtype == np.int64
    assert fused["position_m"].shape == (n, 3) and fused["position_m"].dtype == np.float64
    assert fused["quat_xyzw"].shape == (n, 4) and fused["twist"].shape == (n, 6)
    assert fused["covariance"].shape == (n, 6, 6)
    assert fused["position_sigma_m"].shape == (n, 3)
    np.testing.assert_allclose(fused["position_sigma_m"] ** 2,
                               np.diagonal(fused["covariance"], axis1=1, axis2=2)[:, :3])
    assert fused["flags"].shape == (n,) and fused["flags"].dtype == np.uint16
    assert fused["flag_names"] == ["leg_degraded", "leg_missing", "fk_failed"]
    for k in ("position_m", "velocity_mps", "sigma_position_m", "flags"):
        assert fused["legs"][k].shape == (n, 6), k
    assert fused["legs"]["flags"].dtype == np.uint16
    np.testing.assert_allclose(np.linalg.norm(fused["quat_xyzw"], axis=1), 1.0, atol=1e-9)
    rep = fused["report"]
    assert rep["poses"] == n
    assert rep["fused"]["position_rms_m"] < rep["encoder_only"]["position_rms_m"]
    assert rep["fused"]["orientation_rms_rad"] < rep["encoder_only"]["orientation_rms_rad"]
    # The per-pose series agree with the summary (it leaves out the first 0.5 s).
    err = fused["tool_error"]
    late = err["t_ns"] >= 500_000_000
    rms = float(np.sqrt(np.mean(np.sum(err["position_m"][late] ** 2, axis=1))))
    assert rms == pytest.approx(rep["fused"]["position_rms_m"], rel=1e-9)
    assert np.all(np.isnan(fused["encoder_only_tool_error"]["mahalanobis2"]))


def test_fuse_from_a_config_folder_matches_strut_fuse(run: strut_kf.HexapodRun,
                                                      configs: list[dict[str, Any]],
                                                      fused: dict[str, Any],
                                                      files: dict[str, Path]) -> None:
    legs = files["dir"] / "legs"
    legs.mkdir(exist_ok=True)
    for i, c in enumerate(configs):
        strut_kf.save_config(c, legs / f"leg{i + 1}.json")
    from_dir = strut_kf.fuse_hexapod(files["hex"], legs)
    np.testing.assert_array_equal(from_dir["position_m"], fused["position_m"])
    out = strut("fuse", str(files["hex"]), "--config", str(legs), "-o",
                str(files["dir"] / "fused.mcap"), "--json")
    cli = json.loads(out.stdout)
    rep = from_dir["report"]
    assert cli["poses"] == rep["poses"] and cli["flagged"] == rep["flagged"]
    for which in ("fused", "encoder_only"):
        for k in ("poses", "position_rms_m", "orientation_rms_rad"):
            assert cli[which][k] == pytest.approx(rep[which][k], rel=1e-12), (which, k)
    # A fused file is a hexapod file too.
    assert isinstance(strut_kf.read_run(files["dir"] / "fused.mcap"), strut_kf.HexapodRun)


def test_bad_input_raises_clear_errors(run: strut_kf.HexapodRun, configs: list[dict[str, Any]],
                                       files: dict[str, Path]) -> None:
    with pytest.raises(strut_kf.InvalidParameterError, match="six leg configurations.*got 5"):
        strut_kf.fuse_hexapod(run, configs[:5])
    with pytest.raises(strut_kf.RunFileError, match="not a hexapod file"):
        strut_kf.fuse_hexapod(files["strut"], configs)
    with pytest.raises(strut_kf.RunFileError, match="not a hexapod file"):
        strut_kf.read_hexapod_run(files["strut"])
    strut_run = strut_kf.read_run(files["strut"])
    with pytest.raises(TypeError, match="HexapodRun"):
        strut_kf.fuse_hexapod(strut_run, configs)  # type: ignore[arg-type]
    with pytest.raises(strut_kf.InvalidParameterError, match="not a folder"):
        strut_kf.fuse_hexapod(run, files["strut"])
    with pytest.raises(TypeError, match="six configurations"):
        strut_kf.fuse_hexapod(run, 6)  # type: ignore[arg-type]
    with pytest.raises(TypeError, match="one configuration dict: a hexapod needs six"):
        strut_kf.fuse_hexapod(run, configs[0])  # type: ignore[arg-type]


def test_pose_error_plot(run: strut_kf.HexapodRun, fused: dict[str, Any], tmp_path: Path) -> None:
    fig = plot.pose_error(fused, run, path=tmp_path / "pose.png")
    assert (tmp_path / "pose.png").stat().st_size > 0
    pos, rot = fig.axes
    assert pos.get_ylabel() == "tool-point position error (µm)"
    assert rot.get_ylabel() == "orientation error (µrad)" and rot.get_xlabel() == "time (s)"
    assert fused["tool_error_reference"] == "truth"
    assert pos.get_title() == "gough_stewart_6_6: tool-point error against the true pose"
    assert [t.get_text() for t in pos.get_legend().get_texts()] == [
        "FK of the encoders alone", "FK of the fused legs"]
    # The fused curve is the per-pose error's norm in µm.
    fused_line = pos.get_lines()[1]
    np.testing.assert_allclose(
        fused_line.get_ydata(),
        np.linalg.norm(fused["tool_error"]["position_m"], axis=1) * 1e6)
    # Into the caller's axes.
    from matplotlib.figure import Figure
    mine = Figure().subplots(1, 2)
    assert plot.pose_error(fused, run, ax=mine) is mine[0].figure
    assert mine[1].get_ylabel() == "orientation error (µrad)"
    with pytest.raises(ValueError, match="fuse_hexapod"):
        plot.pose_error({"t_ns": fused["t_ns"]}, run)
