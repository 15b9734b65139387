"""Monte Carlo sweeps: configuration, deterministic draws, backends, resume, failures, CLI.

Most sweeps here use cheap fake evaluators (module-level functions, so that spawned worker
processes can import them); one short draw pair runs the real simulation through the CLI.
"""

from __future__ import annotations

import math
import os
import time
from pathlib import Path

import numpy as np
import pytest

from ffadapt.cli import main
from ffadapt.exceptions import ConfigError, Interrupted
from ffadapt.scenarios import paper
from ffadapt.studies import sweep as S

N = 6  # draws of the small sweeps

# --------------------------------------------------------------------------- fake evaluators


def fake_evaluate(draw: S.Draw, adapt: bool, config: S.SweepConfig) -> S.RunOutcome:
    """A deterministic stand-in for the simulation: the error grows with the target mass."""
    marker = os.environ.get("FFADAPT_TEST_MARKERS")
    if marker:  # let the tests see which draws were evaluated, from any process
        Path(marker, f"{draw.index}-{int(adapt)}").touch()
    e = (1e-3 if adapt else 5e-2) * draw.target_mass / 140.0 * (1 + draw.base_com[0])
    metrics = {
        "rms_position_error": 2 * e,
        "final_position_error": e,
        "rms_orientation_error": 0.1 * e,
        "final_orientation_error": 0.1 * e,
        "final_second_rms_position_error": e,
        "final_target_mass_error": (-0.1 if adapt else -1.0) * draw.target_mass,
        "final_base_mass_error": -168.0 * (1 - draw.base_true_ratio),
    }
    return S.RunOutcome(metrics)


def failing_evaluate(draw: S.Draw, adapt: bool, config: S.SweepConfig) -> S.RunOutcome:
    """Draw 1 diverges (adaptive), draw 2 raises (non-adaptive), draw 3 gives an infinite
    error (adaptive) and draw 4 a NaN position error reported as complete (non-adaptive)."""
    if draw.index == 1 and adapt:
        return S.RunOutcome(
            {"rms_position_error": 3.0}, False, "non-finite state at t = 0.1 s", "non_finite"
        )
    if draw.index == 2 and not adapt:
        raise RuntimeError("solver blew up")
    out = fake_evaluate(draw, adapt, config)
    if draw.index == 3 and adapt:
        out.metrics["final_second_rms_position_error"] = math.inf
    if draw.index == 4 and not adapt:
        out.metrics["final_position_error"] = math.nan
    return out


def dying_evaluate(draw: S.Draw, adapt: bool, config: S.SweepConfig) -> S.RunOutcome:
    """Draw 2 kills its worker process (a segfault, the OOM killer...)."""
    if draw.index == 2:
        time.sleep(0.3)  # let the other draws in flight finish first
        os._exit(1)
    return fake_evaluate(draw, adapt, config)


# --------------------------------------------------------------------------- helpers


@pytest.fixture(scope="module")
def config() -> S.SweepConfig:
    return S.load_config()


def assert_same_table(a, b) -> None:
    """Column by column, NaN equal to NaN; wall_time is the one non-deterministic column."""
    assert a.column_names == b.column_names
    assert a.schema.metadata == b.schema.metadata
    for name in a.column_names:
        if name == "wall_time":
            continue
        x = a.column(name).to_numpy(zero_copy_only=False)
        y = b.column(name).to_numpy(zero_copy_only=False)
        np.testing.assert_array_equal(x, y, err_msg=name)


def write_toml(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "sweep.toml"
    p.write_text(text)
    return p


def run_cli(argv: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(argv)
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------- configuration


def test_default_config_is_centred_on_the_paper(config: S.SweepConfig) -> None:
    def centre(d: S.Distribution) -> float:
        return 0.5 * (d.low + d.high)

    t, b = config.target, config.base
    assert centre(t.mass) == pytest.approx(paper.TARGET_MASS)
    np.testing.assert_allclose([centre(t.Ixx), centre(t.Iyy), centre(t.Izz)], paper.TARGET_INERTIA)
    np.testing.assert_allclose(
        [centre(t.com_x), centre(t.com_y), centre(t.com_z)], paper.TARGET_COM_DEVIATION, atol=1e-15
    )
    np.testing.assert_allclose(
        [centre(b.com_x), centre(b.com_y), centre(b.com_z)], paper.BASE_COM_DEVIATION, atol=1e-15
    )
    assert centre(b.true_ratio) == pytest.approx(0.8)  # §IV: true base 0.8 x planned
    assert config.success_threshold == 0.02


def test_config_round_trips_through_toml(tmp_path: Path) -> None:
    path = write_toml(
        tmp_path,
        '[target]\nmass = { dist = "normal", mean = 140.0, std = 20.0 }\nIxx = 18.0\n'
        "random_rotation = true\n[base]\n"
        'true_ratio = { dist = "loguniform", low = 0.5, high = 1.0 }\n',
    )
    c = S.load_config(path, seed=7, duration=1.5)
    assert (c.seed, c.duration, c.target.random_rotation) == (7, 1.5, True)
    assert (c.target.mass.low, c.target.mass.high) == (80.0, 200.0)  # mean ± 3 std
    again = S.config_from_dict(S.tomllib.loads(c.to_toml()))
    assert again == c
    assert again.fingerprint() == c.fingerprint()


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[target]\nmas = 140.0\n", r"unknown key 'target.mas' \(did you mean 'mass'\?\)"),
        ("[sweeep]\nseed = 1\n", r"unknown key 'sweeep'"),
        ('[target]\nmass = { dist = "uniform", low = 1.0, hihg = 2.0 }\n', r"target.mass.hihg"),
        ('[target]\nmass = { dist = "uniform", low = -10.0, high = 50.0 }\n', "non-positive mass"),
        ("[target]\nmass = 0.0\n", "non-positive mass"),
        ("[target]\nIyy = -1.0\n", "not be positive definite"),
        ("[target]\nIxx = 1.0\nIyy = 1.0\nIzz = 5.0\n", "triangle inequality"),
        ('[target]\nmass = { dist = "uniform", low = 200.0, high = 100.0 }\n', "is above high"),
        ('[target]\nmass = { dist = "gamma", low = 1.0, high = 2.0 }\n', "expected one of"),
        (
            '[target]\nmass = { dist = "normal", mean = 140.0, std = 1.0, low = 150.0, '
            "high = 160.0 }\n",
            "falls",
        ),
        ("[base]\ntrue_ratio = 0.0\n", "true base of non-positive mass"),
        ("[sweep]\nduration = -1.0\n", "duration"),
        ("[sweep]\nseed = -3\n", "seed"),
        ('[target]\nrandom_rotation = "yes"\n', "true or false"),
        ("[target\nmass = 1\n", "cannot read TOML"),
    ],
)
def test_bad_config_is_refused(tmp_path: Path, text: str, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        S.load_config(write_toml(tmp_path, text))


# --------------------------------------------------------------------------- draws


def test_draw_i_is_the_ith_spawned_child(config: S.SweepConfig) -> None:
    for i in (0, 5, 199):
        a = np.random.default_rng(np.random.SeedSequence(123).spawn(200)[i]).random(4)
        b = np.random.default_rng(S.draw_seed(123, i)).random(4)
        np.testing.assert_array_equal(a, b)
    assert S.make_draw(config, 17) == S.make_draw(config, 17)
    assert S.make_draw(config, 17) != S.make_draw(config, 18)


def test_draws_are_rigid_bodies(tmp_path: Path) -> None:
    from ffadapt.dynamics import is_physical

    # ranges where about a third of the independent triples violate the triangle inequality
    c = S.load_config(
        write_toml(
            tmp_path,
            '[target]\nIxx = { dist = "uniform", low = 1.0, high = 10.0 }\n'
            'Iyy = { dist = "uniform", low = 1.0, high = 10.0 }\n'
            'Izz = { dist = "uniform", low = 1.0, high = 10.0 }\nrandom_rotation = true\n',
        )
    )
    a_true = np.concatenate([np.r_[168.0, np.zeros(3), 21.6, 0, 24.0, 0, 0, 26.4], np.zeros(10)])
    for i in range(200):
        draw = S.make_draw(c, i)
        moments = np.array(draw.target_inertia)
        assert moments.min() > 0 and 2 * moments.max() <= moments.sum()
        assert np.linalg.norm(draw.target_rotation) == pytest.approx(1.0, abs=1e-12)
        I_c = draw.target_inertia_matrix()
        np.testing.assert_allclose(np.linalg.eigvalsh(I_c), np.sort(moments), rtol=1e-12)
        true, nominal = S.draw_parameters(draw, a_true, a_true)
        assert is_physical(true[:10]) and is_physical(true[10:])
        assert true[0] == pytest.approx(draw.base_true_ratio * 168.0)
        np.testing.assert_array_equal(nominal, a_true)  # the planned model is not drawn
        np.testing.assert_allclose(nominal[1:4], 0.0)  # planned CoM at the geometric centre
        np.testing.assert_allclose(true[1:4] / true[0], draw.base_com, rtol=1e-12)


# --------------------------------------------------------------------------- sweeps


@pytest.fixture(scope="module")
def reference(config: S.SweepConfig, tmp_path_factory: pytest.TempPathFactory) -> S.SweepResult:
    """An uninterrupted sweep of N fake draws on one local process."""
    out = tmp_path_factory.mktemp("reference")
    return S.run_sweep(config, N, out, workers=1, evaluate=fake_evaluate, progress=False, csv=True)


def test_sweep_writes_table_csv_plots(reference: S.SweepResult) -> None:
    table, out = reference.table, reference.out
    assert table.num_rows == 2 * N
    assert table.column("draw").to_pylist() == [i // 2 for i in range(2 * N)]
    assert table.column("run").to_pylist() == list(S.RUNS) * N
    assert table.column_names[:2] == ["draw", "run"]
    assert table.column_names[-4:] == list(S.STATUS_COLUMNS)
    assert set(S.DRAW_COLUMNS) | set(S.METRIC_COLUMNS) <= set(table.column_names)
    assert_same_table(table, S.read_table(out / "sweep.parquet"))
    assert (out / "sweep.csv").read_text().startswith('"draw","run"')
    for name in ("sweep_errors.png", "sweep_vs_mass.png", "sweep_success.png", "config.toml"):
        assert (out / name).is_file()
    assert S.load_config(out / "config.toml") == S.load_config()
    assert reference.summary.startswith(
        "6 draws: adaptive success 100.0 %, non-adaptive success 0.0 %"
    )


def test_same_table_whatever_the_number_of_workers(
    config: S.SweepConfig, reference: S.SweepResult, tmp_path: Path
) -> None:
    two = S.run_sweep(config, N, tmp_path, workers=2, evaluate=fake_evaluate, progress=False)
    assert_same_table(reference.table, two.table)


@pytest.mark.dask
def test_dask_local_cluster_gives_the_same_table(
    config: S.SweepConfig, reference: S.SweepResult, tmp_path: Path
) -> None:
    pytest.importorskip("distributed", reason="dask.distributed is not installed")
    dask = S.run_sweep(
        config, N, tmp_path, scheduler="local", workers=2, evaluate=fake_evaluate, progress=False
    )
    assert_same_table(reference.table, dask.table)


def test_resume_redoes_only_the_missing_draws(
    config: S.SweepConfig,
    reference: S.SweepResult,
    tmp_path: Path,
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    out = tmp_path / "sweep"
    finished: list[int] = []

    def interrupt(index: int) -> None:  # Ctrl-C in the driver after the third part
        finished.append(index)
        if len(finished) == 3:
            raise KeyboardInterrupt

    with pytest.raises(Interrupted, match=r"3 of 6 draws are kept in .*parts; the same command"):
        S.run_sweep(
            config, N, out, workers=2, evaluate=fake_evaluate, progress=False, on_part=interrupt
        )
    parts = sorted(p.name for p in (out / "parts").iterdir())
    assert parts == [f"draw_{i:06d}.json" for i in sorted(finished)]
    assert not (out / "sweep.parquet").exists()

    markers = tmp_path / "markers"
    markers.mkdir()
    monkeypatch.setenv("FFADAPT_TEST_MARKERS", str(markers))
    resumed = S.run_sweep(config, N, out, workers=2, evaluate=fake_evaluate, progress=False)
    evaluated = {int(p.name.split("-")[0]) for p in markers.iterdir()}
    assert evaluated == set(range(N)) - set(finished)
    assert (resumed.n_new, resumed.n) == (N - 3, N)
    assert "3 resumed" in resumed.summary

    monkeypatch.delenv("FFADAPT_TEST_MARKERS")
    assert_same_table(resumed.table, reference.table)

    # growing n extends the sweep: the first N draws are kept, not redone
    longer = S.run_sweep(config, N + 2, out, workers=2, evaluate=fake_evaluate, progress=False)
    assert longer.n_new == 2
    assert_same_table(longer.table.slice(0, 2 * N), reference.table)


def test_failed_runs_are_recorded_and_do_not_stop_the_sweep(
    config: S.SweepConfig, tmp_path: Path
) -> None:
    res = S.run_sweep(config, N, tmp_path, workers=2, evaluate=failing_evaluate, progress=False)
    rows = {(r["draw"], r["run"]): r for r in res.table.to_pylist()}
    bad = {(1, "adaptive"), (2, "non_adaptive"), (3, "adaptive"), (4, "non_adaptive")}
    assert {k for k, r in rows.items() if r["diverged"]} == bad
    assert rows[1, "adaptive"]["message"] == "non-finite state at t = 0.1 s"
    assert rows[2, "non_adaptive"]["message"] == "RuntimeError: solver blew up"
    assert "final_second_rms_position_error" in rows[3, "adaptive"]["message"]
    assert "final_position_error" in rows[4, "non_adaptive"]["message"]
    assert math.isnan(rows[2, "non_adaptive"]["rms_position_error"])
    assert not rows[2, "adaptive"]["diverged"]  # the other run of the draw is unaffected
    assert "4 diverged (2 adaptive, 2 non-adaptive)" in res.summary
    assert S.success(res.table, 0.02).sum() == N - 2  # the adaptive runs that did not diverge
    # causes: the run's own category, an evaluator that raised, non-finite errors
    assert rows[1, "adaptive"]["stop_reason"] == "non_finite"
    assert rows[2, "non_adaptive"]["stop_reason"] == "evaluation_error"
    assert rows[3, "adaptive"]["stop_reason"] == rows[4, "non_adaptive"]["stop_reason"]
    assert rows[3, "adaptive"]["stop_reason"] == "non_finite"
    assert all(r["stop_reason"] == "" for k, r in rows.items() if k not in bad)
    assert S.stop_reason_counts(res.table) == {
        "non_finite": {"adaptive": 2, "non_adaptive": 1},
        "evaluation_error": {"adaptive": 0, "non_adaptive": 1},
    }
    assert "by cause: non_finite 3, evaluation_error 1" in res.summary


def test_a_dying_worker_loses_nothing(config: S.SweepConfig, tmp_path: Path) -> None:
    res = S.run_sweep(
        config, 4, tmp_path, workers=2, evaluate=dying_evaluate, progress=False, max_attempts=2
    )
    diverged = res.table.column("diverged").to_pylist()
    assert diverged == [False, False, False, False, True, True, False, False]
    message = res.table.column("message").to_pylist()[4]
    assert "died" in message and "gave up after 2 attempts" in message
    assert res.table.column("stop_reason").to_pylist()[4] == "worker_lost"
    assert len(list((tmp_path / "parts").iterdir())) == 4


def test_default_evaluator_keeps_its_fingerprint_name(config: S.SweepConfig) -> None:
    # parts written when the sweep was one module name it so; they must still resume
    assert S.run._qualified_name(S.simulate_draw) == "ffadapt.studies.sweep.simulate_draw"
    assert S.run._qualified_name(fake_evaluate) == f"{__name__}.fake_evaluate"


def test_another_configuration_is_refused_unless_forced(
    config: S.SweepConfig, tmp_path: Path
) -> None:
    S.run_sweep(config, 2, tmp_path, workers=1, evaluate=fake_evaluate, progress=False)
    other = S.load_config(seed=1)
    with pytest.raises(ConfigError, match=r"another configuration \(sweep.seed was 0, now 1\)"):
        S.run_sweep(other, 2, tmp_path, workers=1, evaluate=fake_evaluate, progress=False)
    with pytest.raises(ConfigError, match="another configuration or evaluator"):
        S.run_sweep(config, 2, tmp_path, workers=1, evaluate=failing_evaluate, progress=False)
    # the report section may change: it does not change the rows
    looser = S.config_from_dict({**config.to_dict(), "report": {"success_threshold": 0.1}})
    res = S.run_sweep(looser, 2, tmp_path, evaluate=fake_evaluate, progress=False)
    assert res.n_new == 0 and "non-adaptive success 100.0 %" in res.summary
    forced = S.run_sweep(
        other, 2, tmp_path, workers=1, evaluate=fake_evaluate, progress=False, force=True
    )
    assert forced.n_new == 2
    assert forced.table.column("target_mass")[0].as_py() == S.make_draw(other, 0).target_mass


# --------------------------------------------------------------------------- CLI


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--config", "BAD"], "unknown key 'target.mas'"),
        (["--config", "NEG"], "target.mass: range [-1.0, 1.0] allows non-positive masses"),
        (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
        (["--scheduler", "nowhere"], "expected 'local' or a Dask address"),
        (["--n", "0"], "positive number of draws"),
        (["--workers", "0"], "need at least 1"),
    ],
)
def test_cli_bad_input_is_one_line_and_exit_2_before_any_work(
    tmp_path: Path,
    capsys: pytest.CaptureFixture[str],
    monkeypatch: pytest.MonkeyPatch,
    extra: list[str],
    match: str,
) -> None:
    # [s] port 9 (discard) refuses at once; the Dask backend reads the timeout when connecting
    monkeypatch.setattr(S.backends, "SCHEDULER_TIMEOUT", 1.0)
    bad = write_toml(tmp_path, "[target]\nmas = 1.0\n")
    neg = tmp_path / "neg.toml"
    neg.write_text('[target]\nmass = { dist = "uniform", low = -1.0, high = 1.0 }\n')
    extra = [str(bad) if a == "BAD" else str(neg) if a == "NEG" else a for a in extra]
    out = tmp_path / "out"
    code, _, stderr = run_cli(["sweep", "--out", str(out), "--quiet", *extra], capsys)
    assert code == 2
    assert stderr.count("\n") == 1 and stderr.startswith("ffadapt sweep: error: ")
    assert match in stderr
    assert not out.exists()  # nothing started, nothing written


def test_cli_real_simulation_draw_pair(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The default evaluator wired to the real simulation: one draw, 0.2 s per run.

    This proves the wiring (the draw reaches the plant and the planned model, the metrics
    come back), not the controller's quality: a run that stops early is a diverged row.
    """
    out = tmp_path / "out"
    argv = "sweep --n 1 --duration 0.2 --workers 1 --seed 3 --csv --quiet --out".split()
    code, stdout, _ = run_cli([*argv, str(out)], capsys)
    assert code == 0
    assert stdout.startswith("1 draws: adaptive success")
    assert (out / "sweep.csv").is_file()
    rows = S.read_table(out / "sweep.parquet").to_pylist()
    assert [r["run"] for r in rows] == list(S.RUNS)
    draw = S.make_draw(S.load_config(seed=3), 0)
    for r in rows:
        assert r["target_mass"] == draw.target_mass and r["base_true_ratio"] == draw.base_true_ratio
        assert math.isfinite(r["rms_position_error"]) and r["wall_time"] > 0
        assert r["diverged"] == (r["message"] != ""), r["message"]
        if not r["diverged"]:
            assert r["duration"] == pytest.approx(0.2)  # [s] recorded span
            assert r["final_position_error"] < 0.05  # [m] 0.2 s from rest on the circle
    # without adaptation the estimate stays the planned model: target zero, base of Table III
    non = rows[1]
    rel = 1e-12  # round-off of the parameter conversions
    assert non["final_target_mass_error"] == pytest.approx(-draw.target_mass, rel=rel)
    expected = (1 - draw.base_true_ratio) * paper.BASE_MASS  # planned 168 kg minus the true base
    assert non["final_base_mass_error"] == pytest.approx(expected, rel=rel)


def test_out_that_is_not_a_sweep_directory_is_refused(tmp_path: Path, capsys) -> None:
    """A non-empty directory without config.toml is someone else's: refused, even with
    --force, and its files stay as they were (a sweep used to replace a sweep.csv there)."""
    out = tmp_path / "mine"
    out.mkdir()
    (out / "sweep.csv").write_text("my own table")
    for extra in ([], ["--force"]):
        code = main(["sweep", "--n", "1", "--out", str(out), "--quiet", *extra])
        err = capsys.readouterr().err
        assert code == 2 and err.count("\n") == 1 and "not written by ffadapt" in err, err
    assert (out / "sweep.csv").read_text() == "my own table"
    assert sorted(p.name for p in out.iterdir()) == ["sweep.csv"]
    file = tmp_path / "a_file"
    file.write_text("x")
    assert main(["sweep", "--n", "1", "--out", str(file), "--quiet"]) == 2
    assert "is not a directory" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("flag", "value", "text"),
    [("--duration", "-1", "--duration -1.0"), ("--duration", "nan", "--duration nan")],
)
def test_overrides_are_named_in_errors(flag: str, value: str, text: str, capsys) -> None:
    """A bad command-line override is named as the flag, not blamed on the config file."""
    assert main(["sweep", "--n", "1", flag, value, "--quiet"]) == 2
    err = capsys.readouterr().err
    assert text in err and "sweep_default.toml" not in err, err
