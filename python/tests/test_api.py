"""The Python API against the CLI of the same wheel: equal numbers, identical bytes."""

import filecmp
import json
import math
import subprocess
import sys
import time

import numpy as np
import pytest

import reckon
from conftest import HUSKY_TF, cli, cli_json


def test_read_matches_info_counts_spans_and_first_message(sim_mcap):
    data = reckon.read(sim_mcap)
    info = cli_json("info", sim_mcap)
    assert set(data) == set(info["topics"])
    for topic, stats in info["topics"].items():
        cols = data[topic]
        n = stats["count"]
        if stats["type"] == "tf2_msgs/msg/TFMessage":
            # one row per transform: at least one per message
            assert len(cols["log_time"]) >= n
        else:
            assert len(cols["log_time"]) == n, topic
        assert cols["log_time"].dtype == np.int64
        assert int(cols["log_time"].min()) == stats["first_ns"]
        assert int(cols["log_time"].max()) == stats["last_ns"]
    imu = data["/imu"]
    assert imu["orientation_covariance"].shape == (len(imu["stamp"]), 3, 3)
    # a unit quaternion per sample, an accelerometer that sees gravity
    norm = np.sqrt(sum(imu[f"orientation.{c}"] ** 2 for c in "xyzw"))
    assert np.allclose(norm, 1.0, atol=1e-9)
    assert 9.0 < float(np.mean(imu["linear_acceleration.z"])) < 10.6


def test_read_columns_equal_the_csv_export_of_the_same_recording(sim_mcap, tmp_path):
    # the truth topic through the CLI's TUM-free path: eval of the recording against itself
    # is zero; here the numbers: fuse writes /odometry/filtered, read gives it back exactly
    est = tmp_path / "est.mcap"
    cli("fuse", sim_mcap, "--sensors", "wheel+gyro", "-o", est)
    back = reckon.read(est)["/odometry/filtered"]
    traj = reckon.fuse(sim_mcap, sensors="wheel+gyro")
    assert np.array_equal(back["stamp"], traj.stamps)
    assert np.array_equal(back["pose.position.x"], traj.positions[:, 0])
    assert np.array_equal(back["pose.orientation.w"], traj.orientations[:, 3])
    assert np.array_equal(back["pose.covariance"], traj.covariances)


def test_read_topics_selects_and_a_missing_topic_is_named(sim_mcap):
    d = reckon.read(sim_mcap, topics=["/imu"])
    assert list(d) == ["/imu"]
    with pytest.raises(reckon.ReckonError, match="/nope"):
        reckon.read(sim_mcap, topics=["/nope"])


def test_read_progress_callback_sees_the_total_and_can_stop(sim_mcap):
    seen = []
    reckon.read(sim_mcap, progress=lambda done, total: seen.append((done, total)))
    total = sum(s["count"] for s in cli_json("info", sim_mcap)["topics"].values())
    assert seen[-1] == (total, total)

    def stop(done, total):
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        reckon.read(sim_mcap, progress=stop)


def test_errors_carry_the_cli_message(tmp_path):
    missing = tmp_path / "missing.mcap"
    p = cli("info", missing, check=False)
    assert p.returncode == 1
    with pytest.raises(reckon.ReckonError) as e:
        reckon.read(missing)
    assert str(e.value) in p.stderr
    with pytest.raises(reckon.ReckonError, match="--filter"):
        reckon.fuse(missing, filter="kalman", sensors="wheel")


def test_simulate_writes_the_bytes_the_cli_writes(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    summary = reckon.simulate("thesis-route", seed=3, duration=30, path=a)
    cli_summary = cli_json("simulate", "--seed", "3", "--duration", "30", "-o", b)
    assert filecmp.cmp(a, b, shallow=False)
    cli_summary["output"] = summary["output"]
    assert summary == cli_summary
    with pytest.raises(reckon.ReckonError, match="duration -1"):
        reckon.simulate(duration=-1, path=tmp_path / "c.mcap")
    assert not (tmp_path / "c.mcap").exists()


@pytest.mark.parametrize("ext", ["mcap", "csv", "tum"])
def test_fuse_write_is_byte_identical_to_fuse_o(sim_mcap, tmp_path, ext):
    ours, theirs = tmp_path / f"py.{ext}", tmp_path / f"cli.{ext}"
    t = reckon.fuse(sim_mcap, filter="ekf", sensors="wheel+gyro+gnss", outages=[(30, 60)])
    t.write(ours)
    cli("fuse", sim_mcap, "--filter", "ekf", "--sensors", "wheel+gyro+gnss",
        "--gnss-outage", "30:60", "-o", theirs)
    assert filecmp.cmp(ours, theirs, shallow=False)


def test_fuse_summary_is_fuse_json(sim_mcap):
    t = reckon.fuse(sim_mcap, filter="eskf", sensors="wheel+imu")
    j = cli_json("fuse", sim_mcap, "--filter", "eskf", "--sensors", "wheel+imu")
    assert t.summary == j
    assert len(t) == j["estimates"]
    assert t.positions[-1, 0] == j["final"]["x"]
    df = t.to_pandas()
    assert list(df.columns[:8]) == ["t", "x", "y", "z", "qx", "qy", "qz", "qw"]
    assert df["yaw"].iloc[-1] == j["final"]["yaw"]


def test_eval_equals_eval_json_for_files_and_trajectories(sim_mcap, tmp_path):
    est = tmp_path / "est.mcap"
    cli("fuse", sim_mcap, "--sensors", "wheel", "-o", est)
    flags = ["--align", "se2", "--drift-times", "5,30", "--segments", "50"]
    expected = json.loads(cli("eval", est, "--truth", sim_mcap, *flags, "--json").stdout)
    kw = dict(align="se2", drift_times=[5, 30], segments=[50])
    assert reckon.eval(est, sim_mcap, **kw) == expected
    # the fused trajectory itself, without a file in between
    assert reckon.eval(reckon.fuse(sim_mcap, sensors="wheel"), sim_mcap, **kw) == expected
    # a bad flag is the CLI's error, word for word
    bad = cli("eval", est, "--truth", sim_mcap, "--max-diff=-1", check=False)
    assert bad.returncode != 0 and "--max-diff = -1" in bad.stderr
    with pytest.raises(reckon.ReckonError, match="--max-diff = -1: a time must be"):
        reckon.eval(est, sim_mcap, max_diff=-1)


def test_inspect_equals_inspect_json(sim_mcap):
    assert reckon.inspect(sim_mcap) == cli_json("inspect", sim_mcap)
    # two different values for one pair of frames: the CLI's refusal, word for word
    tfs = ["base_link imu_link 0 0 0 0 0 0", "base_link imu_link 1 0 0 0 0 0"]
    bad = cli("inspect", sim_mcap, *[f"--tf={t}" for t in tfs], check=False)
    assert bad.returncode == 1
    message = bad.stderr.strip().removeprefix("error: ").splitlines()[0]
    with pytest.raises(reckon.ReckonError) as e:
        reckon.inspect(sim_mcap, tf=tfs)
    assert message in str(e.value) or str(e.value) in message, (message, str(e.value))


def test_husky_fuse_eval_against_fix_equals_the_cli(husky, tmp_path):
    bag, cfg = husky / "test1.bag", husky / "ekf_bag1.yaml"
    t = reckon.fuse(bag, config=cfg, tf=HUSKY_TF)
    est = tmp_path / "husky.mcap"
    cli("fuse", bag, "--config", cfg, "--tf", HUSKY_TF, "-o", est)
    t.write(tmp_path / "py.mcap")
    assert filecmp.cmp(est, tmp_path / "py.mcap", shallow=False)
    kw = dict(truth_topic="/fix", align="se2", max_diff=0.05)
    m = reckon.eval(t, bag, **kw)
    expected = json.loads(cli("eval", est, "--truth", bag, "--truth-topic", "/fix",
                              "--align", "se2", "--max-diff", "0.05", "--json").stdout)
    assert m == expected
    # robot_localization's own regression value for this bag and config, within its tolerance
    end = t.positions[-1]
    assert math.dist(end, (-40.0454, -76.9988, -2.6974)) < 1.0452


def test_husky_to_evo_gives_evos_ape(husky):
    pytest.importorskip("evo")
    from evo.core import metrics, sync

    bag = husky / "test1.bag"
    ekf = reckon.fuse(bag, config=husky / "ekf_bag1.yaml", tf=HUSKY_TF)
    ukf = reckon.fuse(bag, config=husky / "ukf_bag1.yaml", filter="ukf", tf=HUSKY_TF)
    # evo's APE of the EKF track against the UKF track, and reckon's on the same pair
    ref, est = sync.associate_trajectories(ukf.to_evo(), ekf.to_evo(), max_diff=0.01)
    ape = metrics.APE(metrics.PoseRelation.translation_part)
    ape.process_data((ref, est))
    ours = reckon.eval(ekf, ukf, max_diff=0.01)["ape"]
    ours = ours.get("stats", ours)
    assert abs(ape.get_statistic(metrics.StatisticsType.rmse) - ours["rmse"]) < 1e-9


def _without_wall_time(df):
    return df.drop(columns=["filter_wall_s"])


def test_study_equals_study_csv_and_json(tmp_path):
    import pandas as pd

    flags = ["--seeds", "3", "--filters", "ekf,eskf", "--sensors", "wheel,wheel+gyro",
             "--drift-times", "5,30", "--scenario", "thesis-route"]
    csv = tmp_path / "study.csv"
    expected = json.loads(cli("study", *flags, "--csv", csv, "--json").stdout)
    seen = []
    df = reckon.study(
        "thesis-route", seeds=3, filters=["ekf", "eskf"], sensors="wheel,wheel+gyro",
        drift_times=[5, 30], progress=lambda done, total: seen.append((done, total)),
    )
    want = pd.read_csv(csv, **reckon._exact_floats(pd))
    assert list(df.columns) == list(want.columns)
    assert len(df) == 3 * 2 * 2
    pd.testing.assert_frame_equal(_without_wall_time(df), _without_wall_time(want), check_exact=True)
    assert df.attrs["summary"] == expected
    assert seen and seen[-1][1] == 3
    with pytest.raises(reckon.ReckonError, match="--seeds"):
        reckon.study(seeds=0)


def test_advise_equals_advise_json(tmp_path):
    space = tmp_path / "space.toml"
    space.write_text(
        'sensor_sets = ["wheel", "wheel+gyro"]\nfilters = ["ekf"]\nimu_grades = ["cheap"]\n'
        'imu_rates_hz = [100.0]\nencoder_ticks = [256, 4096]\n'
    )
    req = "p95 drift at 20 s <= 5 m"
    flags = ["--scenario", "straight", "--require", req, "--space", space, "--seeds", "3",
             "--min-seeds", "2"]
    expected = cli_json("advise", *flags)
    got = reckon.advise(req, scenario="straight", space=space, seeds=3, min_seeds=2)
    assert expected["choice"] is not None or expected["frontier"]
    assert got == expected
    with pytest.raises(reckon.ReckonError, match="requirement"):
        reckon.advise("p95 drift at 30 s <= banana m", space=space, seeds=3)


def test_the_wheels_reckon_script_is_the_cli(sim_mcap):
    p = cli("--version")
    assert p.stdout.strip() == f"reckon {reckon.__version__}"
    bad = cli("fuse", sim_mcap, "--sensors", "nothing", check=False)
    assert bad.returncode == 1 and "nothing" in bad.stderr


def test_import_is_fast():
    code = "import time; t = time.perf_counter(); import reckon; print(time.perf_counter() - t)"
    runs = [float(subprocess.check_output([sys.executable, "-c", code])) for _ in range(3)]
    assert min(runs) < 0.1, runs
