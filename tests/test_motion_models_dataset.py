"""The footstep dataset format: write/read round trip and clear errors on bad data."""

import json
import os

import numpy as np
import pytest
from numpy.testing import assert_allclose

from quadstep.errors import UsageError
from quadstep.motion_models.dataset import (COLUMNS, CSV_NAME, META_NAME, make_samples, read_dataset,
                                            write_dataset)


def random_samples(n=20, seed=0, runs=("a", "b")):
    rng = np.random.default_rng(seed)
    return make_samples(
        run_id=np.array([runs[i % len(runs)] for i in range(n)]), time_s=np.arange(n) * 0.3,
        dt_s=np.full(n, 0.3), swing_diagonal=np.arange(n) % 2,
        v_com_B=rng.normal(size=(n, 3)), v_com_prev_B=rng.normal(size=(n, 3)),
        v_ref=rng.normal(size=(n, 3)), v_ref_prev=rng.normal(size=(n, 3)),
        feet_rel_B=rng.normal(size=(n, 8)), com_displacement_B=rng.normal(size=(n, 3)),
        feet_displacement_B=rng.normal(size=(n, 4, 2)), v_com_next_B=rng.normal(size=(n, 3)))


META = {"source": {"kind": "test"}, "controller": {"id": "test-controller"}}


def test_round_trip(tmp_path):
    samples = random_samples()
    meta = write_dataset(tmp_path / "d", samples, META)
    data = read_dataset(str(tmp_path / "d"))
    assert len(data) == 20 and meta["n_runs"] == 2 and data.meta["format_version"] == 1
    for name in COLUMNS[1:]:
        assert_allclose(data.columns[name], samples[name], rtol=0, atol=0)
    # swing mean: diagonal 0 = FL+RR
    assert_allclose(data.swing_foot_displacement_B[0], 0.5 * (data.feet_displacement_B[0, 0] + data.feet_displacement_B[0, 3]))
    assert_allclose(data.swing_foot_displacement_B[1], 0.5 * (data.feet_displacement_B[1, 1] + data.feet_displacement_B[1, 2]))
    with open(tmp_path / "d" / CSV_NAME) as f:
        assert f.readline().strip().split(",") == COLUMNS


def _edit_csv(folder, edit, rehash=True):
    from quadstep.motion_models.dataset import sha256_file
    path = os.path.join(folder, CSV_NAME)
    with open(path) as f:
        lines = f.read().splitlines()
    lines = edit(lines)
    with open(path, "w") as f:
        f.write("\n".join(lines) + ("\n" if lines else ""))
    if rehash:
        meta_path = os.path.join(folder, META_NAME)
        meta = json.load(open(meta_path))
        meta["footsteps_sha256"] = sha256_file(path)
        json.dump(meta, open(meta_path, "w"))


@pytest.mark.parametrize("edit, message", [
    (lambda L: [L[0].replace("com_dx_m,", "")] + [",".join(l.split(",")[:-1]) for l in L[1:]], "lacks columns"),
    (lambda L: L[:1], "no samples"),
    (lambda L: [L[0], L[1].replace(L[1].split(",")[5], "nan", 1)] + L[2:], "NaN"),
    (lambda L: [L[0], L[1] + ",1"] + L[2:], "fields"),
])
def test_bad_csv_is_a_clear_error(tmp_path, edit, message):
    write_dataset(tmp_path / "d", random_samples(), META)
    _edit_csv(str(tmp_path / "d"), edit)
    with pytest.raises(UsageError, match=message):
        read_dataset(str(tmp_path / "d"))


def test_edited_file_hash_and_version(tmp_path):
    write_dataset(tmp_path / "d", random_samples(), META)
    _edit_csv(str(tmp_path / "d"), lambda L: L[:-1], rehash=False)
    with pytest.raises(UsageError, match="sha256"):
        read_dataset(str(tmp_path / "d"))
    meta_path = tmp_path / "d" / META_NAME
    meta = json.loads(meta_path.read_text())
    meta["format_version"] = 99
    meta_path.write_text(json.dumps(meta))
    with pytest.raises(UsageError, match="format_version 99"):
        read_dataset(str(tmp_path / "d"))
    with pytest.raises(UsageError, match="no such folder"):
        read_dataset(str(tmp_path / "missing"))


def test_writer_refuses_nan_and_missing_controller(tmp_path):
    samples = random_samples()
    samples["com_dx_m"][3] = np.nan
    with pytest.raises(UsageError, match="com_dx_m"):
        write_dataset(tmp_path / "d", samples, META)
    with pytest.raises(UsageError, match="controller"):
        write_dataset(tmp_path / "d", random_samples(), {"source": {}})
    assert not (tmp_path / "d").exists()
