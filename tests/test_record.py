"""The record: the columnar trace, the lecture's trace.csv layout kept byte for byte, old
files read back, and the typed summary's JSON round trip."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from posectl import load_config
from posectl.control.lecture import LECTURE_CSV
from posectl.jobs import run, summary_of
from posectl.record.files import load_run, write_run
from posectl.record.summary import RunSummary
from posectl.record.trace import CORE_COLUMNS, Trace

# Three rows of a trace.csv written before the contract redesign (commit 883680f).
OLD_TRACE = """\
t,x,y,yaw,e_x,e_y,e_yaw,theta,xc_dot,yc_dot,yawc_dot,v,omega,phi_r,phi_l,phi_r_n,phi_l_n,mode,phi_r_meas,phi_l_meas,x_true,y_true,yaw_true
0.0,0.0002514604421867866,-0.00026420972658260377,0.002235496770916612,0.2997485395578132,-1.9997357902734174,3.1393571568188765,-1.4220099783355256,0.1498742697789066,-0.9998678951367087,-1.4242454751064422,1.011038132053818,-1.4242454751064408,7.952056471012328,12.787187263424963,6.218769075007995,10.0,translate,0.0,0.0,0.0,0.0,0.0
0.05,0.009959800234306081,-0.001071338746322222,0.0012622048534201014,0.2900401997656939,-1.9989286612536779,3.140330448736373,-1.4267040964778308,0.14502009988284695,-0.9994643306268389,-1.427966301331251,1.009930580567489,-1.4279663013312511,7.934381104586327,12.78214362500319,6.207394735469769,10.0,translate,2.0,2.0,0.009750000000000002,0.0,0.0
12.05,0.321366721206852,-1.9854349673070069,-3.127249128077362,-0.021366721206852013,-0.01456503269299314,-0.014343525512430233,-2.5432755675805776,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,0.0,reached,-0.04738504865652638,0.04738504865652644,0.32190133807075855,-1.9878116230321996,-3.1260323820343676
"""


def test_an_old_trace_csv_reads_back_and_writes_byte_for_byte(tmp_path: Path) -> None:
    old = tmp_path / "old.csv"
    old.write_text(OLD_TRACE, newline="\r\n")  # as the csv module writes it
    trace = Trace.read_csv(old)
    assert len(trace) == 3 and trace.modes() == ["translate", "translate", "reached"]
    # The file's v, omega are the generator's: the trace's v_gen, omega_gen.
    assert trace["v_gen"][0] == 1.011038132053818 and trace["omega_gen"][1] == -1.4279663013312511
    assert np.all(np.isnan(trace["v"]))  # the sent velocity is not in the file
    v, _ = trace.sent_velocity(load_config().robot.description())
    assert v[0] == pytest.approx(0.0975 * (6.218769075007995 + 10.0) / 2)
    assert trace["x_true"][1] == 0.009750000000000002
    again = tmp_path / "again.csv"
    trace.write_csv(again)
    assert again.read_bytes() == old.read_bytes()


def test_a_run_writes_the_lecture_layout_and_reads_back(tmp_path: Path) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [1, 1, 45]}})
    result = run(config)
    trace = result.trace
    assert trace.columns[: len(CORE_COLUMNS)] == CORE_COLUMNS
    write_run(tmp_path, summary_of(result, config), trace)
    header = (tmp_path / "trace.csv").read_text().splitlines()[0].split(",")
    assert header == [h for h, _ in LECTURE_CSV]
    saved = load_run(tmp_path)
    for name in ("t", "x", "e_yaw", "theta", "v_gen", "phi_r", "phi_l_n"):
        np.testing.assert_array_equal(saved.trace[name], trace[name])
    assert saved.trace.modes() == trace.modes()
    # The sent velocity in memory is the forward kinematics of the sent wheel speeds.
    v, omega = trace.sent_velocity(result.robot)
    np.testing.assert_allclose(trace["v"], v, atol=1e-15)
    np.testing.assert_allclose(trace["omega"], omega, atol=1e-15)


def test_the_summary_round_trips_through_json(tmp_path: Path) -> None:
    config = load_config(overrides={"run": {"backend": "kinematic", "goal": [-1, 0.5, 180]}})
    result = run(config)
    summary = summary_of(result, config, ["a warning"])
    data = json.loads(summary.to_json())
    assert list(data)[:8] == ["reached", "reason", "detail", "time_s", "steps", "start", "goal",
                              "final"]  # fmt: skip
    again = RunSummary.from_json(summary.to_json())
    assert again.to_dict() == summary.to_dict()
    assert again.goal.x == -1.0 and again.robot == result.robot
    assert summary.position_error_m == result.position_error
    with pytest.raises(ValueError, match="not a JSON object"):
        RunSummary.from_json("[1, 2]")
