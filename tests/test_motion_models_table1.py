"""analysis/table1.py runs on any dataset + model set (the surrogate's later): here synthetic ones."""

import json
import os
import subprocess
import sys

from quadstep.cli import main

from test_motion_models import synthetic_dataset, true_models

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def test_table1_script_on_held_out_runs(tmp_path):
    synthetic_dataset(tmp_path / "d", true_models(), noise=0.01, n=240)
    assert main(["fit", "--data", str(tmp_path / "d"), "--out", str(tmp_path / "m")]) == 0
    out = tmp_path / "t1"
    subprocess.run([sys.executable, os.path.join(ROOT, "analysis", "table1.py"), "--models", str(tmp_path / "m"),
                    "--data", str(tmp_path / "d"), "--out", str(out), "--figure", str(tmp_path / "f.png")],
                   check=True, capture_output=True)
    report = json.loads((tmp_path / "t1.json").read_text())
    assert set(report) >= {"n_train", "n_test", "rmse"} and report["n_test"] > 0
    assert 0.005 < report["rmse"]["cdm"]["full"] < 0.015
    assert (tmp_path / "f.png").stat().st_size > 1000
    assert "paper's Table I" in (tmp_path / "t1.md").read_text()
