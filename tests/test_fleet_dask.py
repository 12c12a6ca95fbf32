"""``socbounds fleet``: telemetry datasets, their errors, and Dask equal to one machine."""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import pytest

import socbounds as sb
from socbounds.studies.fleet import (
    find_partitions,
    read_results,
    read_telemetry,
    run_fleet,
    write_demo_fleet,
)


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    """Three synthetic cells of 2 min (own profiles, initial states, noise)."""
    root = tmp_path_factory.mktemp("telemetry")
    meta = write_demo_fleet(root, 3, seed=4, duration=120.0)
    return root, meta


@pytest.mark.slow
def test_demo_fleet_cells_differ(demo):
    root, meta = demo
    parts = find_partitions(root)
    assert [p.cell_id for p in parts] == ["cell-00000", "cell-00001", "cell-00002"]
    info = list(meta["per_cell"].values())
    assert len({c["plant_soc0"] for c in info}) == 3
    assert len({c["noise_seed"] for c in info}) == 3
    fleet = read_telemetry(root)
    volts = [m.voltage[:20] for _, m in fleet]
    assert not np.array_equal(volts[0], volts[1])
    # written again with the same seed: the same telemetry
    again = write_demo_fleet(root.parent / "again", 3, seed=4, duration=120.0)
    assert again["per_cell"] == meta["per_cell"]


@pytest.mark.slow
def test_in_process_run_equals_estimate_fleet(demo, cell, tmp_path):
    root, _ = demo
    run = run_fleet(root, tmp_path / "out", cell, workers=0, progress=False, soc0=0.4)
    assert run.samples == read_telemetry(root).samples and run.throughput > 0
    expected = sb.estimate_fleet(cell, read_telemetry(root), soc0=0.4).to_frame()
    pd.testing.assert_frame_equal(read_results(tmp_path / "out"), expected, check_exact=True)


def _write(root, name, frame):
    path = root / name
    path.parent.mkdir(parents=True, exist_ok=True)
    if frame is None:  # a file that is not Parquet
        path.write_text("not telemetry\n")
        return
    frame.to_parquet(path, index=False)


def _frame(n=6, **changes):
    frame = pd.DataFrame({"Time [s]": np.arange(n, dtype=float), "Current [A]": 1.0,
                          "Voltage [V]": 3.7})
    return frame.assign(**changes)


@pytest.mark.parametrize(("files", "message"), [
    ({"cell_id=a/p.parquet": _frame().drop(columns="Current [A]")},
     r"missing column\(s\) \['Current \[A\]'\]"),
    ({"cell_id=a/p.parquet": _frame(**{"Time [s]": [0.0, 1.0, 3.0, 2.0, 4.0, 5.0]})},
     r"cell 'a': time is not increasing at sample 3"),
    ({"cell_id=a/p.parquet": _frame(cell_id=["a"] * 5 + ["b"])},
     r"row 5 is of cell 'b', unknown in the partition of cell 'a'"),
    ({"one.parquet": _frame(cell_id=["a"] * 3 + ["b"] * 3)},
     r"holds cells 'a' and 'b' \(row 3\)"),
    ({"one.parquet": _frame()}, r"missing column\(s\) \['cell_id'\]"),
    ({"one.parquet": _frame(cell_id=None)}, r"one.parquet: row 0 has no cell id"),
    ({"cell_id=a/p.parquet": _frame(cell_id=["a"] * 3 + [None] * 3)},
     r"p.parquet: row 3 has no cell id"),
    ({"one.parquet": _frame(cell_id="a"), "cell_id=a/p.parquet": _frame()},
     r"cell 'a' appears in two partitions"),
    ({"cell_id=a/p.parquet": _frame().iloc[0:0]}, "has no data rows"),
    ({}, "empty telemetry dataset"),
    ({"cell_id=a/p.csv": None}, r"cell_id=a: a cell's folder without Parquet files"),
    ({"day=1/cell_id=a/p.parquet": _frame()},
     r"empty telemetry dataset .*\(day=1\) are not cell_id=\.\.\. folders"),
    ({"cell_id=a/p.parquet": _frame(**{"Voltage [V]": 3700.0})},
     r"cell 'a' .*millivolts read as volts.*s, A and V"),
    ({"cell_id=a/p.parquet": _frame(24, **{
        "Current [A]": np.tile([0.0, 0.0, 0.0, -2.0], 6),
        "Voltage [V]": np.tile([3.3, 3.3, 3.3, 3.25], 6)})},
     r"cell 'a' .*current looks inverted.*positive on discharge"),
])
def test_telemetry_errors(tmp_path, cell, files, message):
    root = tmp_path / "telemetry"
    root.mkdir()
    for name, frame in files.items():
        _write(root, name, frame)
    with pytest.raises(sb.InputError, match=message):
        run_fleet(root, tmp_path / "out", cell, workers=0, progress=False)


@pytest.mark.slow
def test_unreachable_scheduler_is_a_quick_clear_error(demo, cell, tmp_path):
    root, _ = demo
    start = time.perf_counter()
    with pytest.raises(sb.InputError, match=r"cannot reach the Dask scheduler at "
                                            r"tcp://127\.0\.0\.1:9 within 0\.5 s"):
        run_fleet(root, tmp_path / "out", cell, scheduler="tcp://127.0.0.1:9",
                  connect_timeout=0.5, progress=False)
    assert time.perf_counter() - start < 10.0


@pytest.fixture(scope="module")
def cluster():
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as local:
        yield local


@pytest.mark.slow
def test_dask_on_two_workers_equals_one_machine(demo, cell, cluster, tmp_path):
    root, _ = demo
    run = run_fleet(root, tmp_path / "dask", cell, scheduler=cluster.scheduler_address,
                    progress=False, mode="hull", soc0=0.35)
    assert len(cluster.workers) == 2 and cluster.scheduler_address in run.where
    assert sorted(c["cell_id"] for c in run.cells) == ["cell-00000", "cell-00001",
                                                       "cell-00002"]
    single = sb.estimate_fleet(cell, read_telemetry(root), mode="hull", soc0=0.35)
    pd.testing.assert_frame_equal(read_results(tmp_path / "dask"), single.to_frame(),
                                  check_exact=True)


@pytest.mark.slow
def test_dask_reports_a_bad_partition(demo, cell, cluster, tmp_path):
    root = tmp_path / "telemetry"
    _write(root, "cell_id=a/p.parquet", _frame())
    _write(root, "cell_id=b/p.parquet", _frame(cell_id=["b"] * 5 + ["zz"]))
    with pytest.raises(sb.InputError, match="unknown in the partition of cell 'b'"):
        run_fleet(root, tmp_path / "out", cell, scheduler=cluster.scheduler_address,
                  progress=False)


@pytest.mark.slow
def test_cli_fleet_demo_then_fleet(tmp_path):
    from typer.testing import CliRunner

    from socbounds.cli import app

    runner = CliRunner()
    demo = runner.invoke(app, ["fleet-demo", "--cells", "2", "--out", str(tmp_path / "t"),
                               "--duration", "60", "--seed", "3"])
    assert demo.exit_code == 0, demo.output
    run = runner.invoke(app, ["fleet", str(tmp_path / "t"), "--out", str(tmp_path / "r"),
                              "--workers", "0"])
    assert run.exit_code == 0, run.output
    assert sorted(read_results(tmp_path / "r")["cell_id"].unique()) == ["cell-00000",
                                                                        "cell-00001"]


@pytest.mark.slow
def test_cli_fleet_error_is_one_line(tmp_path):
    import os
    import subprocess
    import sys
    from pathlib import Path

    src = str(Path(__file__).resolve().parents[1] / "src")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        p for p in (src, os.environ.get("PYTHONPATH")) if p)}
    done = subprocess.run([sys.executable, "-m", "socbounds", "fleet", str(tmp_path / "none")],
                          capture_output=True, text=True, check=False, env=env)
    assert done.returncode == 2
    assert done.stderr.strip() == f"error: no such telemetry dataset: {tmp_path / 'none'}"


def test_a_cells_parts_are_read_in_natural_order(tmp_path):
    """Dask writes part.0 ... part.10: part.10 follows part.9, not part.1."""
    folder = tmp_path / "telemetry" / "cell_id=a"
    folder.mkdir(parents=True)
    for k in range(12):
        _frame(5, **{"Time [s]": 5.0 * k + np.arange(5.0)}).to_parquet(
            folder / f"part.{k}.parquet", index=False)
    (part,) = find_partitions(tmp_path / "telemetry")
    assert [f.name for f in part.files] == [f"part.{k}.parquet" for k in range(12)]


def test_pq_files_and_nested_partitions_are_read(tmp_path):
    """``.pq`` is Parquet, as for ``socbounds estimate``; a cell's folder partitioned
    further (``partition_cols=["cell_id", "day"]``) is read whole, its days in order."""
    whole = _frame(12, **{"Current [A]": np.arange(12.0)})
    root = tmp_path / "telemetry"
    _write(root, "cell_id=a/part.pq", whole)
    _write(root, "b.pq", whole.assign(cell_id="b"))
    whole.assign(cell_id="c", day=np.arange(12) // 1).to_parquet(
        root, partition_cols=["cell_id", "day"], index=False)
    parts = find_partitions(root)
    assert [p.cell_id for p in parts] == ["a", "c", None]
    assert [f.parent.name for f in parts[1].files] == [f"day={k}" for k in range(12)]
    assert parts[1].label == str(root.resolve() / "cell_id=c")
    fleet = read_telemetry(root)
    assert fleet.cell_ids == ("a", "c", "b")
    for _, meas in fleet:
        np.testing.assert_array_equal(meas.time, whole["Time [s]"])
        np.testing.assert_array_equal(meas.current, whole["Current [A]"])
