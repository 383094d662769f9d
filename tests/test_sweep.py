"""rp sweep: the same results on one worker, all local workers and Dask; bad points; resume; key paths."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from rplang.cli import main
from rplang.sweep import Axis, Sweep, run_sweep
from rplang.sweep.grid import load_grid

ROOT = Path(__file__).resolve().parents[1]
PROGRAM = str(ROOT / "programs" / "pickup_rod.rp")
CELL = str(ROOT / "programs" / "pickup_rod.cell.toml")
NOISE = Axis("sensors.{Sensor1,Sensor2}.noise", (0.01, 0.02))
ESTIMATORS = Axis("mapping.*.ESTIMATOR", ("linear", "isotonic"))
#: The issue's sweep, 20 seeds × 2 noise levels × 2 estimators, of 10 executions so that three engines stay quick.
DONE_WHEN = Sweep(PROGRAM, executions=10, seeds=20, grid=(NOISE, ESTIMATORS))


def test_one_worker_all_local_workers_and_dask_give_identical_results(tmp_path: Path) -> None:
    from distributed import LocalCluster

    one = run_sweep(DONE_WHEN, workers=1, output=tmp_path / "one.jsonl")
    local = run_sweep(DONE_WHEN, output=tmp_path / "all.jsonl")  # every core (at least 2 processes here)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        dask = run_sweep(DONE_WHEN, dask=cluster.scheduler_address, output=tmp_path / "dask.jsonl")
        cli = ["sweep", PROGRAM, "--seeds", "2", "-n", "2", "--dask", cluster.scheduler_address, "--no-plot", "-q"]
        assert main([*cli, "-o", str(tmp_path / "cli.jsonl")]) == 0  # rp sweep --dask ADDRESS
    assert len((tmp_path / "cli.jsonl").read_text().splitlines()) == 2
    assert len(one.rows) == 80 and not one.errors
    assert one.rows == local.rows == dask.rows
    files = {(tmp_path / f"{n}.jsonl").read_bytes() for n in ("one", "all", "dask")}
    assert len(files) == 1  # the files too, byte for byte, whatever order the runs finished in
    assert len({r["seed"] for r in one.rows}) == 20  # every point meets the same 20 seeds
    noisy = [s for s in one.summaries if s.point.label()["sensors.{Sensor1,Sensor2}.noise"] == 0.02]
    assert all(s.runs == 20 and s.stats["Distance"]["hit_rate"].n == 20 for s in noisy)


def test_rp_sweep_prints_the_table_and_writes_plots(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.jsonl"
    argv = ["sweep", PROGRAM, "--seeds", "3", "-n", "5", "-o", str(out), "--set",
            "sensors.{Sensor1,Sensor2}.noise=0.01,0.02", "--set", "mapping.*.ESTIMATOR=linear,isotonic"]  # fmt: skip
    assert main(argv) == 0
    printed = capsys.readouterr().out
    assert "12 runs (4 points × 3 seeds) of 5 executions" in printed
    assert "---Distance---" in printed and "---Rotation---" in printed and "motions/exec" in printed
    assert len([line for line in printed.splitlines() if line.startswith(("0.01 ", "0.02 "))]) == 4
    plots = sorted(p.name for p in (tmp_path / "r-plots").iterdir())
    assert "Distance-vs-sensors._Sensor1_Sensor2_.noise.png" in plots and len(plots) == 4
    assert len(out.read_text().splitlines()) == 12


def test_a_run_is_reproduced_by_rp_run_with_its_seed(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    result = run_sweep(Sweep(PROGRAM, executions=8, seeds=2), workers=1)
    row = result.rows[1]
    assert main(["run", PROGRAM, "-n", "8", "--seed", str(row["seed"]), "--no-store", "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["summary"]["mappings"] == row["mappings"]
    assert row["cycle_time_mean"] == report["summary"]["cycle_time_mean"]
    done = [e["moves"] for e in report["executions"] if e["error"] is None]
    assert row["moves"] == pytest.approx(sum(done) / len(done))


def test_a_bad_point_is_recorded_and_the_sweep_goes_on_to_exit_70(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "bad.jsonl"
    grid = tmp_path / "bad.sweep.toml"  # a grid file's values are tried when their point runs (--set's before)
    grid.write_text("[grid]\nsensors.Sensor1.noise = [0.01, -0.01]\n")
    code = main(["sweep", PROGRAM, "--grid", str(grid), "--seeds", "2", "-n", "3", "-o", str(out), "--no-plot",
                 "--workers", "1"])  # fmt: skip
    assert code == 70
    err = capsys.readouterr().err
    # the message points at the value in the grid file, with its line and a caret, as a cell file's would
    assert err.splitlines()[-4:] == [
        "rp: point 1 (sensors.Sensor1.noise = -0.01): a run could not run:",
        f"{grid}:2:32: error: sensors.Sensor1.noise: expected a number in volts of at least 0, got -0.01",
        " 2 | sensors.Sensor1.noise = [0.01, -0.01]",
        "   |                                ^^^^^",
    ]
    rows = [json.loads(line) for line in out.read_text().splitlines()]
    assert [r["error"] is None for r in rows] == [True, True, False, False]
    message = "sensors.Sensor1.noise: expected a number in volts of at least 0, got -0.01"
    assert rows[2]["error"] == f"{grid}:2:32: {message}"
    assert rows[2]["error_at"] == [str(grid), 2, 32, 2, 37]
    assert "Traceback" not in err


@pytest.mark.parametrize(
    ("code", "text", "where", "message"),
    [
        # a bad point (70): the value is tried when its point runs, and pointed at in the grid file
        (
            70,
            '[grid]\n"mapping.*.ESTIMATOR" = ["linear", "cubic"]\n',
            "2:36",
            "mapping.Distance.ESTIMATOR: expected one",
        ),
        (70, "[grid.sensors.Sensor1]\nspike_rate = [0.1, 2]\n", "2:20", "sensors.Sensor1.spike_rate: expected a share"),
        (70, "[configurations.a]\n[configurations.b]\nsensors.Sensor1.noise = -1\n", "3:25", "sensors.Sensor1.noise:"),
        (70, "[grid]\nrun.calibration = 'guess'\n", "2:19", "run.calibration: expected one of learn, frozen"),
        # a mistake of the file or a key path (65): refused before anything runs
        (65, 'executions = "ten"\n', "1:14", "executions: expected a whole number of at least 1, got 'ten'"),
        (65, "seeds = [1, 2, 1]\n", "1:16", "seeds: 1 is given twice (values 1 and 3)"),
        (65, "grid = 3\n", "1:8", "grid: expected a table"),
        (65, "[gird]\n", "1:1", "gird: unknown key (known: executions, seeds"),
        (65, "[grid]\nsensors.Sensor1.noise = []\n", "2:25", "grid.sensors.Sensor1.noise: expected at least one value"),
        (65, "[grid]\nsensors.Sensor1.noise = [0.01, 0.02, 0.01]\n", "2:38", "0.01 is given twice (values 1 and 3)"),
        (65, "[grid.sensors.Sensor1]\nnoize = [0.01]\n", "2:1", "grid.sensors.Sensor1.noize: unknown key (known here"),
        (65, "[grid]\nmotion.speed.x = [1]\n", "2:1", "motion.speed is a value, not a table"),
        (65, '[grid]\n"sensors.{Sensor1,Sensor9}.noise" = [1]\n', "2:1", "no table in sensors named 'Sensor9'"),
        (65, "[sample]\nsensors.Sensor1.noise = {uniform = [0.1]}\n", "2:25", "sample.sensors.Sensor1.noise: expected"),
        (65, "[sample]\npoints = 2\n", "1:1", "sample: no key to draw"),
        (65, "[sample]\nsensors.Sensor1.noise = [0.01]\n", "1:1", "sample.points: missing"),
        (65, "[sample]\npoints = 3\nsensors.Sensor1.noise = [0.01, 0.02]\n", "2:10", "drew the same values"),
        (
            65,
            "[configurations.a]\nmotion.speed = 9\n[grid]\nmotion.speed = [1]\n",
            "2:1",
            "a.motion.speed: set twice: motion.speed (line 4) sets it too; keep one of them",
        ),
        (
            65,
            '[grid]\n"motion.speed" = [1]\n[sample]\npoints = 1\nmotion.speed = [2]\n',
            "5:1",
            "sample.motion.speed: set twice: motion.speed (line 2) sets it too; keep one of them",
        ),
        (65, "[grid]\nsensors.Sensor1.noise = [0.01] # \udcff\n", "2:34", "not UTF-8 text: byte 0xff"),
        (65, "this is not toml\n", "1:6", "not valid TOML: Expected '=' after a key"),
        (65, "executions = 5\n  executions = 6 # again\n", "2:3", "not valid TOML: this key is set twice in the file"),
        # two keys that set one thing: the point would run on one value and be labelled with both
        (
            65,
            '[grid]\n"mapping.*.FORGET" = [0.9]\nmapping.Distance.FORGET = [0.8]\n',
            "3:1",
            "set twice: mapping.*.FORGET (line 2) sets mapping.Distance.FORGET too; set the others by name "
            "(mapping.Rotation.FORGET)",
        ),
        (
            65,
            '[grid]\n"sensors.*.noise" = [0.01]\n[configurations.a]\nsensors.Sensor1.noise = 0.03\n',
            "4:1",
            "a.sensors.Sensor1.noise: set twice: sensors.*.noise (line 2) sets sensors.Sensor1.noise too; set",
        ),
        (
            65,
            '[grid]\nmapping.Distance.FORGET = [0.9]\n"mapping.*.FORGET" = [0.8]\n',
            "3:1",
            "set twice: mapping.Distance.FORGET (line 2) sets it too; set the others by name (mapping.Rotation.FORGET)",
        ),
        # a TOML date or time: no key takes one (its label could not be written to the results)
        (65, "[grid]\nsensors.Sensor1.noise = [0.01, 1979-05-27]\n", "2:32", "noise: a date or time is not a value"),
        (65, "[grid]\nmapping.Distance.FORGET = 12:00:00\n", "2:27", "FORGET: a date or time is not a value"),
        (65, "seeds = [1, 1979-05-27]\n", "1:13", "seeds: a date or time is not a value"),
        (65, "[sample]\npoints = 2\nsensors.Sensor1.noise = [[1979-05-27]]\n", "3:26", "a date or time is not"),
        (65, "[sample]\npoints = 2\nsensors.Sensor1.noise = [0.01, 1979-05-27]\n", "3:32", "noise: a date or time"),
        (65, "[sample]\npoints = 2\nsensors.Sensor1.noise = {uniform = [0, 12:00:00]}\n", "3:40", "uniform: a date"),
        (65, "[configurations.a]\nmapping.Distance.FORGET = 1979-05-27\n", "2:27", "a.mapping.Distance.FORGET: a date"),
        (65, "[configurations.a.sensors]\nSensor1 = {noise = [0.01, 12:00:00]}\n", "2:27", "Sensor1.noise: a date"),
    ],
)
def test_a_grid_file_mistake_is_shown_at_its_line_and_column(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], code: int, text: str, where: str, message: str
) -> None:
    grid = tmp_path / "g.sweep.toml"
    grid.write_bytes(text.encode("utf-8", "surrogateescape"))
    out = tmp_path / "r.jsonl"
    args = ["--seeds", "1", "-n", "2", "--no-plot", "--workers", "1", "-q"]
    assert main(["sweep", PROGRAM, "--grid", str(grid), "-o", str(out), *args]) == code
    lines = capsys.readouterr().err.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith(f"{grid}:{where}: error: "))
    assert message in lines[at] and lines[at + 2].strip(" |^") == "" and "^" in lines[at + 2]
    assert out.exists() == (code == 70)
    if code == 70:
        assert lines[at - 1].endswith("a run could not run:")


def test_a_bad_mapping_row_or_calibration_mode_is_a_bad_point_not_a_crash() -> None:
    from rplang.errors import UsageError
    from rplang.sweep.grid import Origin

    grid = Origin("g.sweep.toml", "grid")  # values of a grid file are tried when their point runs
    axes = (
        Axis("mapping.Distance.FORGET", (0.9,), grid),
        Axis("mapping.Distance.ESTIMATOR", ("linear", "cubic"), grid),
    )
    result = run_sweep(Sweep(PROGRAM, executions=2, seeds=1, grid=axes), workers=1)
    errors = [r["error"] for r in result.rows]
    assert "mapping Distance: FORGET weighs tuples" in errors[0]
    assert errors[1].startswith("mapping.Distance.ESTIMATOR: expected one of linear, isotonic, pchip")  # no file here
    odd = Sweep(PROGRAM, executions=2, seeds=1, grid=(Axis("run.calibration", ("guess",), grid),))
    assert "run.calibration: expected one of learn, frozen, oracle" in run_sweep(odd, workers=1).rows[0]["error"]
    with pytest.raises(UsageError, match=r"--set: mapping\.Distance\.ESTIMATOR: expected one of"):  # as --set: at once
        run_sweep(Sweep(PROGRAM, executions=2, seeds=1, grid=(Axis("mapping.Distance.ESTIMATOR", ("cubic",)),)))


@pytest.mark.parametrize(
    ("key", "message"),
    [
        ("sensors.Sensor9.noise=0.01", "no table in sensors named 'Sensor9' (there are: Sensor1, Sensor2, ForceZ)"),
        ("sensors.Sensor1.nosie=0.01", "sensors.Sensor1.nosie: unknown key (known here:"),
        ("sensors.Sensor1=0.01", "sensors.Sensor1 is a table: name one of its keys"),
        ("mapping.Distanse.ESTIMATOR=linear", "no mapping 'Distanse' (there are: Distance, Rotation)"),
        ("mapping.Distance.ESTIMATE=linear", "no mapping row 'ESTIMATE'"),
        ("mapping.Rotation.SENSORS=Sensor2", "SENSORS says what the task measures"),
        ("run.seed=3", "the only run key is run.calibration"),
    ],
)
def test_a_key_that_names_nothing_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], key: str, message: str
) -> None:
    out = tmp_path / "r.jsonl"
    assert main(["sweep", PROGRAM, "-o", str(out), "--set", key]) == 64
    err = capsys.readouterr().err
    assert f"--set: {key.split('=')[0]}: " in err and message in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("setting", "message"),
    [
        ("sensors.Sensor1.noise=0.01,high", 'sensors.Sensor1.noise: expected a number in volts, got "high"'),
        ("sensors.Sensor1.noize=0.01", "sensors.Sensor1.noize: unknown key (known here: kind,"),  # said once
        ("mapping.Distance.ESTIMATOR=linear,cubic", "mapping.Distance.ESTIMATOR: expected one of linear, isotonic"),
        ("mapping.*.FORGET=2", "mapping.*.FORGET: mapping.Distance.FORGET: expected a factor"),
        ("run.calibration=guess", "run.calibration: expected one of learn, frozen, oracle, got 'guess'"),
        ("mapping.Distance.FORGET={a=1}", "mapping.Distance.FORGET: a sweep cannot write dict values"),
        ("mapping.Distance.FORGET=12:00:00", "mapping.Distance.FORGET: a date or time is not a value a key takes"),
        ("sensors.Sensor1.noise=0.01,0.01", "sensors.Sensor1.noise: 0.01 is given twice (values 1 and 2)"),
        (
            "sensors.{Sensor1,Sensor2}.spike_rate=0.1,2",
            "sensors.{Sensor1,Sensor2}.spike_rate: sensors.Sensor1.spike_rate: expected a share of readings",
        ),
    ],
)
def test_a_wrong_set_value_is_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], setting: str, message: str
) -> None:
    out = tmp_path / "r.jsonl"
    assert main(["sweep", PROGRAM, "--seeds", "2", "-n", "5", "-o", str(out), "--set", setting]) == 64
    err = capsys.readouterr().err
    assert err == f"rp: error: --set: {message}" + err.split(message, 1)[1] and err.count("\n") == 1
    assert not out.exists()


def test_a_rule_between_rows_names_the_mapping_that_breaks_it(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # Rotation keeps its hybrid ESTIMATOR, which takes FORGET: only Distance, made linear, breaks the rule
    args = ["--set", "mapping.Distance.ESTIMATOR=linear", "--set", "mapping.*.FORGET=0.9", "--seeds", "1", "-n", "2"]
    assert main(["sweep", PROGRAM, *args, "-o", str(tmp_path / "r.jsonl"), "-q", "--workers", "1"]) == 70
    err = capsys.readouterr().err
    assert "mapping Distance: FORGET weighs tuples" in err and "Rotation" not in err


def test_a_rule_between_rows_is_judged_with_the_other_axes(tmp_path: Path) -> None:
    # FORGET alone would be refused with the program's linear ESTIMATOR; with the isotonic axis it runs
    args = ["--set", "mapping.*.FORGET=0.9", "--set", "mapping.*.ESTIMATOR=isotonic", "--seeds", "1", "-n", "2"]
    assert main(["sweep", PROGRAM, *args, "-o", str(tmp_path / "r.jsonl"), "-q", "--workers", "1"]) == 0


@pytest.mark.parametrize(
    ("seeds", "message"),
    [
        ("1,1", "--seeds 1,1: 1 is given twice (values 1 and 2)"),  # was "--set: seeds: ..."
        ("3..1", '--seeds 3..1: expected "low..high" with low <= high'),
        ("abc", "--seeds abc: expected a number of seeds, or seeds such as 1,2,3 or 1..20"),
        ("1,1979-05-27", "--seeds 1,1979-05-27: a date or time is not a value a key takes"),
    ],
)
def test_wrong_seeds_are_named_as_given(capsys: pytest.CaptureFixture[str], seeds: str, message: str) -> None:
    assert main(["sweep", PROGRAM, "--seeds", seeds]) == 64
    assert capsys.readouterr().err.startswith(f"rp: error: {message}")


def test_a_cell_file_given_as_the_grid_is_told_to_go_to_cell(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["sweep", PROGRAM, "--grid", str(CELL), "-o", str(tmp_path / "r.jsonl")]) == 65
    err = capsys.readouterr().err
    assert "unknown key (known: executions" in err and "is this a cell file? (--cell takes one)" in err


def test_a_grid_file_with_a_wrong_key_is_exit_65_naming_file_and_key(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    grid = tmp_path / "g.sweep.toml"
    grid.write_text("seeds = 2\n[grid]\nsensors.Sensor3.noise = [0.01]\n")
    assert main(["sweep", PROGRAM, "--grid", str(grid)]) == 65
    expected = f"{grid}:3:1: error: grid.sensors.Sensor3.noise: no table in sensors named 'Sensor3'"
    assert capsys.readouterr().err.startswith(expected)
    grid.write_text("seeds = [\n")
    assert main(["sweep", PROGRAM, "--grid", str(grid)]) == 65
    assert f"{grid}:" in capsys.readouterr().err


def test_a_grid_file_nested_or_quoted_keys_ranges_configurations_and_a_sample(tmp_path: Path) -> None:
    grid = tmp_path / "g.sweep.toml"
    grid.write_text(
        """executions = 4
seeds = [1, 2]
[grid]
sensors.Sensor1.noise = [0.01, 0.02]
"cell.units" = "3..5"
[configurations.paper]
"mapping.*.ESTIMATOR" = "linear"
[configurations.oracle]
run.calibration = "oracle"
[sample]
points = 2
"mapping.Distance.SAMPLES" = { integers = [1, 3] }
"""
    )
    sweep = load_grid(grid, PROGRAM)
    assert [a.key for a in sweep.grid] == ["sensors.Sensor1.noise", "cell.units"]
    assert sweep.grid[1].values == (3, 4, 5)
    points = sweep.points()
    assert len(points) == 2 * 2 * 3 * 2
    assert points[0].label()["configuration"] == "paper"
    assert ("mapping.*.ESTIMATOR", "linear") in points[0].settings
    drawn = [p.label()["mapping.Distance.SAMPLES"] for p in points]
    assert drawn == [p.label()["mapping.Distance.SAMPLES"] for p in load_grid(grid, PROGRAM).points()]  # reproducible
    assert {p.label()["mapping.Distance.SAMPLES"] for p in points} <= {1, 2, 3}
    assert sweep.run_seeds() == (1, 2)


def test_frozen_and_oracle_calibrations() -> None:
    modes = Axis("run.calibration", ("learn", "frozen", "oracle"))
    result = run_sweep(Sweep(PROGRAM, executions=20, seeds=[1, 2], grid=(modes,)), workers=1)
    by = {s.point.label()["run.calibration"]: s for s in result.summaries}
    rows = {r["label"]["run.calibration"]: r for r in result.rows}
    assert rows["frozen"]["mappings"]["Distance"]["tuples"] == 0  # nothing learnt
    assert rows["oracle"]["mappings"]["Distance"]["tuples"] > 10  # the true curve's samples, and nothing added
    assert rows["learn"]["mappings"]["Distance"]["tuples"] >= 19
    hits = {mode: by[mode].stats["Distance"]["hit_rate"].mean for mode in by}
    assert hits["oracle"] > hits["learn"] > hits["frozen"]


def test_derived_seeds_are_distinct_and_follow_the_root() -> None:
    seeds = Sweep(PROGRAM, seeds=50).run_seeds()
    assert len(set(seeds)) == 50 and all(0 <= s < 2**31 for s in seeds)
    assert Sweep(PROGRAM, seeds=50, seed=1).run_seeds() != seeds
    assert Sweep(PROGRAM, seeds=50).run_seeds() == seeds


def test_block_learning_curves_and_units_per_seed() -> None:
    sweep = Sweep(PROGRAM, executions=10, seeds=[4, 5], block=5, grid=(Axis("cell.units", ("seed",)),))
    rows = run_sweep(sweep, workers=1).rows
    assert [len(r["blocks"]["Distance"]["hit_rate"]) for r in rows] == [2, 2]
    assert rows[0]["mappings"] != rows[1]["mappings"]


def test_a_block_of_one_gives_each_executions_searches() -> None:
    rows = run_sweep(Sweep(PROGRAM, executions=30, seeds=[3, 4], block=1), workers=1).rows
    for r in rows:
        searched = r["blocks"]["Distance"]["searches"]
        assert len(searched) == 30 and set(searched) <= {0.0, 1.0, None}
        assert sum(s for s in searched if s is not None) == r["mappings"]["Distance"]["searches"]
    assert any(r["mappings"]["Distance"]["searches"] > 0 for r in rows)


def test_resume_after_a_cut_file_ends_with_the_uninterrupted_results(tmp_path: Path) -> None:
    sweep = Sweep(PROGRAM, executions=4, seeds=3, grid=(NOISE,))
    whole = tmp_path / "whole.jsonl"
    run_sweep(sweep, workers=1, output=whole)
    lines = whole.read_text().splitlines(keepends=True)
    cut = tmp_path / "cut.jsonl"
    cut.write_text("".join(lines[3:5]) + lines[1][:40])  # two finished runs, and one cut while written
    resumed = run_sweep(sweep, workers=1, output=cut, resume=True)
    assert cut.read_bytes() == whole.read_bytes()
    assert len(resumed.rows) == 6


def test_resume_refuses_the_results_of_another_sweep(tmp_path: Path) -> None:
    from rplang.errors import ConfigError

    out = tmp_path / "r.jsonl"
    run_sweep(Sweep(PROGRAM, executions=3, seeds=1), workers=1, output=out)
    before = out.read_bytes()
    with pytest.raises(ConfigError, match="is not a run of this sweep"):
        run_sweep(Sweep(PROGRAM, executions=4, seeds=1), workers=1, output=out, resume=True)
    assert out.read_bytes() == before  # nothing lost


def test_resume_refuses_runs_made_from_another_version_of_the_program(tmp_path: Path) -> None:
    from rplang.errors import ConfigError

    program = tmp_path / "pickup_rod.rp"
    text = Path(PROGRAM).read_text(encoding="utf-8")
    program.write_text(text, encoding="utf-8")
    sweep = Sweep(str(program), executions=3, seeds=2)
    whole = tmp_path / "whole.jsonl"
    run_sweep(sweep, workers=1, output=whole)
    out = tmp_path / "r.jsonl"
    out.write_text(whole.read_text().splitlines(keepends=True)[0])  # one of two runs finished
    program.write_text(text.replace("CONST searchstep   = 20 mm;", "CONST searchstep   = 15 mm;"), encoding="utf-8")
    before = out.read_bytes()
    with pytest.raises(ConfigError, match=r"run 1 .* was made from another version of the program"):
        run_sweep(sweep, workers=1, output=out, resume=True)
    assert out.read_bytes() == before  # nothing lost
    program.write_text(text, encoding="utf-8")  # the program as it was: the same sweep, resumed
    run_sweep(sweep, workers=1, output=out, resume=True)
    assert out.read_bytes() == whole.read_bytes()


def test_resume_refuses_runs_of_another_cell(tmp_path: Path) -> None:
    from rplang.errors import ConfigError

    cell = (ROOT / "programs" / "pickup_rod.cell.toml").read_text(encoding="utf-8")
    program = tmp_path / "pickup_rod.rp"
    program.write_text(Path(PROGRAM).read_text(encoding="utf-8"), encoding="utf-8")
    (tmp_path / "pickup_rod.cell.toml").write_text(cell, encoding="utf-8")
    out = tmp_path / "r.jsonl"
    run_sweep(Sweep(str(program), executions=2, seeds=1), workers=1, output=out)
    assert '"made": "' in out.read_text()
    (tmp_path / "pickup_rod.cell.toml").write_text(cell + "\n# a comment: the same tables\n", encoding="utf-8")
    run_sweep(Sweep(str(program), executions=2, seeds=1), workers=1, output=out, resume=True)
    changed = cell.replace("noise = 0.010 ", "noise = 0.020 ", 1)
    assert changed != cell
    (tmp_path / "pickup_rod.cell.toml").write_text(changed, encoding="utf-8")
    with pytest.raises(ConfigError, match="was made from another version of the program, a file it imports, the cell"):
        run_sweep(Sweep(str(program), executions=2, seeds=1), workers=1, output=out, resume=True)


def test_an_existing_results_file_needs_resume(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.jsonl"
    out.write_text("keep me\n")
    assert main(["sweep", PROGRAM, "-o", str(out), "--seeds", "1", "-n", "1"]) == 64
    assert "--resume continues it" in capsys.readouterr().err
    assert out.read_text() == "keep me\n"


def test_ctrl_c_writes_what_finished_and_resume_ends_as_an_uninterrupted_sweep(tmp_path: Path) -> None:
    args = ["sweep", PROGRAM, "--seeds", "12", "-n", "25", "--set", "sensors.Sensor1.noise=0.01,0.02", "--no-plot"]
    whole = tmp_path / "whole.jsonl"
    assert main([*args, "--workers", "1", "-o", str(whole), "-q"]) == 0
    out = tmp_path / "killed.jsonl"
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    child = subprocess.Popen(
        [sys.executable, "-m", "rplang", *args, "--workers", "2", "-o", str(out)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and (not out.exists() or len(out.read_text().splitlines()) < 2):
        time.sleep(0.05)
    child.send_signal(signal.SIGINT)
    _, err = child.communicate(timeout=60)
    finished = len(out.read_text().splitlines())
    if child.returncode == 130:  # interrupted (on a slow machine it may have finished first: then 0)
        assert f"rp: interrupted: {finished} runs of 24 written to {out}" in err
        assert 2 <= finished < 24
    else:
        assert child.returncode == 0
    assert "Traceback" not in err
    assert main([*args, "--workers", "2", "-o", str(out), "--resume", "-q"]) == 0
    assert out.read_bytes() == whole.read_bytes()


def test_a_sweep_stopped_before_any_run_leaves_no_results_file(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from rplang.sweep import engines

    def interrupted(job: object, runs: object) -> object:
        raise KeyboardInterrupt
        yield

    monkeypatch.setattr(engines, "serial", interrupted)
    out = tmp_path / "r.jsonl"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(Sweep(PROGRAM, executions=1, seeds=1), workers=1, output=out)
    assert not out.exists()  # so the next sweep need not --resume an empty file


def test_a_bug_in_one_run_is_recorded_as_such_and_the_sweep_goes_on(monkeypatch: pytest.MonkeyPatch) -> None:
    from rplang.sweep import runs

    real = runs.run_one

    def buggy(job: runs.Job, run: runs.RunSpec) -> dict[str, object]:
        if run.replicate == 0:
            raise TypeError("unsupported operand")
        return real(job, run)

    monkeypatch.setattr(runs, "run_one", buggy)
    result = run_sweep(Sweep(PROGRAM, executions=2, seeds=2), workers=1)
    assert result.rows[0]["error"] == "internal error (a bug in rp, please report it): TypeError: unsupported operand"
    assert result.rows[1]["error"] is None and result.failed


def test_a_random_sample_runs_its_drawn_points_reproducibly() -> None:
    from rplang.sweep import Sample

    keys = {"sensors.Sensor1.noise": {"uniform": [0.005, 0.02]}, "mapping.*.ESTIMATOR": ["linear", "pchip"]}
    sample = Sample(3, keys)
    sweep = Sweep(PROGRAM, executions=3, seeds=1, sample=sample)
    first = run_sweep(sweep, workers=1)
    again = run_sweep(sweep, workers=1)
    assert first.rows == again.rows and not first.errors
    noise = [r["label"]["sensors.Sensor1.noise"] for r in first.rows]
    assert len(set(noise)) == 3 and all(0.005 <= v <= 0.02 for v in noise)
    assert {r["label"]["mapping.*.ESTIMATOR"] for r in first.rows} <= {"linear", "pchip"}


def test_failed_executions_are_counted_named_and_exit_70(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "r.jsonl"
    code = main(["sweep", PROGRAM, "--seeds", "2", "-n", "3", "--max-steps", "5", "--workers", "1", "-o", str(out)])
    assert code == 70
    captured = capsys.readouterr()
    assert "rp: point 0 (the only point): 6 executions failed; the first: " in captured.err
    assert "plots: none (nothing but the seed varies)" in captured.out
    assert [json.loads(line)["failed"] for line in out.read_text().splitlines()] == [3, 3]


def test_cell_units_can_be_swept_on_a_cell_file_without_a_cell_table(tmp_path: Path) -> None:
    text = (ROOT / "programs" / "pickup_rod.cell.toml").read_text()
    start, end = text.index("[cell]"), text.index("[workspace]")
    (tmp_path / "bare.cell.toml").write_text(text[:start] + text[end:])
    sweep = Sweep(PROGRAM, executions=20, seeds=1, cell=str(tmp_path / "bare.cell.toml"),
                  grid=(Axis("cell.units", (0, 1)),))  # fmt: skip
    rows = run_sweep(sweep, workers=1).rows
    assert [r["error"] for r in rows] == [None, None] and rows[0]["mappings"] != rows[1]["mappings"]


def test_the_imported_files_travel_with_the_job_and_a_changed_library_is_checked_again(tmp_path: Path) -> None:
    from rplang.sweep import plan
    from rplang.sweep.runs import run_batch

    library, program = tmp_path / "lib" / "reach.rp", tmp_path / "main.rp"
    library.parent.mkdir()
    library.write_text("CONST far = 100;\n")
    program.write_text('IMPORT "lib/reach.rp";\nPROGRAM main() {\n  MOVE HERE + {x: far};\n}\n')
    sweep = Sweep(str(program), executions=1, seeds=1)
    ready = plan(sweep)
    assert ready.job.imports == ((str(library), "CONST far = 100;\n"),)
    assert not run_sweep(sweep, workers=1).failed
    library.write_text("CONST far = 5000;\n")  # now outside the workspace: this process checks it again
    assert run_sweep(sweep, workers=1).failed
    library.unlink()  # a worker reads the library from the job, not from its disk
    [(_, _, outcome)] = run_batch(ready.job, ready.runs)
    assert outcome.get("error") is None and not outcome.get("failed"), outcome


def test_the_summary_counts_one_plot_as_one_png(monkeypatch: pytest.MonkeyPatch) -> None:
    from rplang.sweep import command, plots

    monkeypatch.setattr(plots, "plot_sweep", lambda *_: [Path("a.png")])
    assert command._plots([], ["sensors.Sensor1.noise"], "out") == "1 PNG in out"
    monkeypatch.setattr(plots, "plot_sweep", lambda *_: [Path("a.png"), Path("b.png")])
    assert command._plots([], ["sensors.Sensor1.noise"], "out") == "2 PNGs in out"


def test_counts_read_as_words() -> None:
    from rplang.messages import counted

    assert [counted(n, "PNG") for n in (0, 1, 2)] == ["0 PNGs", "1 PNG", "2 PNGs"]


def test_resume_says_a_run_without_a_fingerprint_came_from_an_older_rp(tmp_path: Path) -> None:
    import json

    from rplang.errors import ConfigError

    sweep = Sweep(PROGRAM, executions=3, seeds=2)
    whole = tmp_path / "whole.jsonl"
    run_sweep(sweep, workers=1, output=whole)
    first = json.loads(whole.read_text().splitlines()[0])
    del first["made"]  # as an rp before the fingerprint wrote it
    out = tmp_path / "r.jsonl"
    out.write_text(json.dumps(first) + "\n")
    before = out.read_bytes()
    with pytest.raises(ConfigError, match=r"run 1 .* was written by an older rp"):
        run_sweep(sweep, workers=1, output=out, resume=True)
    assert out.read_bytes() == before  # nothing lost


def test_a_run_whose_places_do_not_pair_with_its_settings_is_a_bug_said_at_once() -> None:
    from rplang.sweep.keys import Key, KeyPathError
    from rplang.sweep.runs import RunSpec, _placed

    key = Key("mapping.Distance.FORGET", "mapping", (("Distance", "FORGET"),))
    error = KeyPathError("mapping.Distance.FORGET: expected a factor", "mapping.Distance.FORGET")
    assert _placed(error, RunSpec(0, 0, 1, ((key, 2.0),))) is error  # built in code: no place to point at
    with pytest.raises(RuntimeError, match="1 places do not pair with its 2 settings"):  # a bug, not a bad value
        _placed(error, RunSpec(0, 0, 1, ((key, 2.0), (key, 3.0)), (None,)))


def test_a_wrong_row_value_another_setting_writes_over_is_refused_all_the_same() -> None:
    """`mapping.*.FORGET = 2.0` then `mapping.Distance.FORGET = 0.9`: Distance's 2.0 never stands, yet it is wrong
    (a point that ran on 0.9 would be labelled FORGET 2.0)."""
    from rplang.api import load
    from rplang.sweep.keys import Key, KeyPathError, mapping_variant

    mappings = load(PROGRAM).program.mappings
    every = Key("mapping.*.FORGET", "mapping", (("Distance", "FORGET"), ("Rotation", "FORGET")))
    one = Key("mapping.Distance.FORGET", "mapping", (("Distance", "FORGET"),))
    other = Key("mapping.Rotation.FORGET", "mapping", (("Rotation", "FORGET"),))
    variant = mapping_variant(mappings, [(every, 0.8), (one, 0.9), (other, 0.95)])
    assert (variant["Distance"].forget_factor, variant["Rotation"].forget_factor) == (0.9, 0.95)
    with pytest.raises(KeyPathError, match=r"mapping\.Distance\.FORGET: ") as caught:  # only shadowed values wrong
        mapping_variant(mappings, [(every, 2.0), (one, 0.9), (other, 0.95)])
    assert caught.value.key == "mapping.Distance.FORGET"


def test_two_set_keys_that_set_one_thing_are_refused_before_anything_runs(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    args = ["--set", "mapping.*.FORGET=0.9", "--set", "mapping.Distance.FORGET=0.8", "-o", str(tmp_path / "r.jsonl")]
    assert main(["sweep", PROGRAM, *args]) == 64
    assert capsys.readouterr().err.startswith(
        "rp: error: --set: mapping.Distance.FORGET: set twice: --set mapping.*.FORGET sets mapping.Distance.FORGET"
    )


def test_two_configurations_may_set_one_thing_each_its_own_way() -> None:
    from rplang.sweep.planning import plan

    configurations = {"a": {"mapping.*.FORGET": 0.9}, "b": {"mapping.Distance.FORGET": 0.8}}
    ready = plan(Sweep(PROGRAM, executions=2, seeds=(1,), configurations=configurations))
    assert [p.label() for p in ready.points] == [{"configuration": "a"}, {"configuration": "b"}]


def test_a_key_s_paths_name_each_thing_it_sets_as_a_key_path_would() -> None:
    """One spelling of a target, for a message that names what two keys both set and for a bad point's place."""
    from rplang.sweep.keys import Key

    assert Key("mapping.*.FORGET", "mapping", (("Distance", "FORGET"), ("Rotation", "FORGET"))).paths == (
        "mapping.Distance.FORGET",
        "mapping.Rotation.FORGET",
    )
    assert Key("run.calibration", "run", (("calibration",),)).paths == ("run.calibration",)
    assert Key("sensors.*.noise", "cell", (("sensors", "Sensor1", "noise"),)).paths == ("sensors.Sensor1.noise",)


@pytest.mark.parametrize(
    ("text", "given", "message"),
    [
        # a --set key and one of the grid file's that set one thing: the --set key is refused, exit 64
        ("[sample]\npoints = 1\nmotion.speed = [2]\n", "motion.speed=1", "motion.speed: set twice: motion.speed ("),
        ("[configurations.a]\nmotion.speed = 9\n", "motion.speed=1", "motion.speed: set twice: motion.speed ("),
        ('[sample]\npoints = 1\n"sensors.*.noise" = [0.01]\n', "sensors.Sensor1.noise=0.02", "sensors.Sensor1.noise:"),
        ("[grid]\nmapping.Distance.FORGET = [0.9]\n", "mapping.*.FORGET=0.8", "mapping.*.FORGET: set twice: "),
    ],
)
def test_a_set_key_that_sets_what_a_grid_file_key_sets_is_the_command_line_s_mistake(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], text: str, given: str, message: str
) -> None:
    """--set's keys join the grid file's at the end: the clash was blamed on the file's key (65, at its line)."""
    grid = tmp_path / "g.sweep.toml"
    grid.write_text(text)
    args = ["--grid", str(grid), "--set", given, "-o", str(tmp_path / "r.jsonl"), "-q"]
    assert main(["sweep", PROGRAM, *args]) == 64
    err = capsys.readouterr().err
    assert err.startswith(f"rp: error: --set: {message}") and f"({grid}, line " in err


def test_a_set_key_that_sets_what_another_sets_names_it() -> None:
    from rplang.errors import UsageError
    from rplang.sweep.planning import plan

    both = (Axis("mapping.Distance.FORGET", (0.9,)), Axis("mapping.*.FORGET", (0.8,)))
    with pytest.raises(UsageError) as caught:
        plan(Sweep(PROGRAM, executions=2, seeds=(1,), grid=both))
    assert caught.value.message == (
        "--set: mapping.*.FORGET: set twice: --set mapping.Distance.FORGET sets it too; set the others by name "
        "(mapping.Rotation.FORGET)"
    )


def test_a_sweep_of_one_run_says_one_run(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The results line said "(1 runs)"."""
    out = tmp_path / "one.jsonl"
    assert main(["sweep", PROGRAM, "--seeds", "1", "-n", "1", "-o", str(out), "--no-plot", "--workers", "1"]) == 0
    printed = capsys.readouterr().out.splitlines()
    assert printed[0].endswith(": 1 run (1 point × 1 seed) of 1 execution on 1 worker (this process)")
    assert printed[-1] == f"  results: {out} (1 run)"
