"""A sweep's parts are checked before they are merged: rows that are not the draw's are
evaluated again, never put in the table as they are.

A part with this configuration's fingerprint but rows that are empty, one, duplicated, of
another draw, missing a column or of the wrong types gave tables of 18, 19 or 22 rows for 20
draws, or TypeError, ValueError and RecursionError tracebacks; a FIFO among the parts hung a
resume (tests/test_output_safety.py refuses it in one line).
"""

from __future__ import annotations

import copy
import json
import os
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_sweep import assert_same_table, fake_evaluate

from ffadapt.studies import sweep as S
from ffadapt.studies.sweep.storage import SweepDirectory, check_rows, rows_to_table

N = 3


@pytest.fixture(scope="module")
def config() -> S.SweepConfig:
    return S.load_config()


@pytest.fixture(scope="module")
def finished(config: S.SweepConfig, tmp_path_factory: pytest.TempPathFactory) -> S.SweepResult:
    out = tmp_path_factory.mktemp("parts") / "sweep"
    return S.run_sweep(config, N, out, workers=1, evaluate=fake_evaluate, progress=False)


@pytest.fixture(scope="module")
def fingerprint(config: S.SweepConfig) -> str:
    return config.fingerprint(S.run._qualified_name(fake_evaluate))


def _part(finished: S.SweepResult, i: int) -> dict[str, Any]:
    return json.loads((finished.out / "parts" / f"draw_{i:06d}.json").read_text())


def _damage(kind: str, rows: list[dict[str, Any]]) -> Any:
    rows = copy.deepcopy(rows)
    if kind == "empty":
        return []
    if kind == "one row":
        return rows[:1]
    if kind == "duplicated":
        return [rows[0], rows[0]]
    if kind == "three rows":
        return [*rows, rows[1]]
    if kind == "wrong draw":
        rows[1]["draw"] += 1
        return rows
    if kind == "another draw's columns":
        rows[0]["target_mass"] *= 1.5
        return rows
    if kind == "missing column":
        del rows[1]["final_position_error"]
        return rows
    if kind == "string metric":
        rows[0]["rms_position_error"] = "0.1"
        return rows
    if kind == "bool draw":
        rows[0]["draw"] = True
        return rows
    if kind == "list message":
        rows[1]["message"] = ["x"]
        return rows
    if kind == "not a list":
        return {"rows": rows}
    if kind == "unknown run":
        rows[0]["run"] = "mystery"
        return rows
    raise AssertionError(kind)


KINDS = ["empty", "one row", "duplicated", "three rows", "wrong draw", "another draw's columns",
         "missing column", "string metric", "bool draw", "list message", "not a list",
         "unknown run"]  # fmt: skip


@pytest.mark.parametrize("kind", KINDS)
def test_a_part_with_bad_rows_is_evaluated_again(
    config, finished, fingerprint, tmp_path: Path, kind: str
) -> None:
    out = tmp_path / "sweep"
    import shutil

    shutil.copytree(finished.out, out)
    part = _part(finished, 1)
    part["rows"] = _damage(kind, part["rows"])
    (out / "parts" / "draw_000001.json").write_text(json.dumps(part))
    done, foreign, damaged = SweepDirectory(out).scan(N, fingerprint, config)
    assert sorted(done) == [0, 2] and damaged == [1] and not foreign
    resumed = S.run_sweep(config, N, out, workers=1, evaluate=fake_evaluate, progress=False)
    assert resumed.n_new == 1 and "1 damaged parts evaluated again" in resumed.summary
    assert resumed.table.num_rows == 2 * N
    assert_same_table(resumed.table, finished.table)
    assert check_rows(_part(resumed, 1)["rows"], 1, config) is None  # replaced by a good one


@pytest.mark.parametrize(
    "text",
    ["[" * 100_000 + "]" * 100_000, '{"draw": 1, "rows": ' + "[" * 50_000 + "]" * 50_000 + "}",
     "", "\x00\xff", '{"draw": 1}', "null"],
)  # fmt: skip
def test_an_unreadable_part_is_evaluated_again(config, finished, fingerprint, tmp_path, text):
    """JSON nested 100 000 deep raised RecursionError."""
    out = tmp_path / "sweep"
    import shutil

    shutil.copytree(finished.out, out)
    (out / "parts" / "draw_000001.json").write_text(text)
    assert SweepDirectory(out).scan(N, fingerprint, config)[2] == [1]


# --------------------------------------------------------------------------- random rows

_VALUES = st.one_of(
    st.none(), st.booleans(), st.integers(-2, 2), st.floats(), st.text(max_size=3),
    st.lists(st.integers(), max_size=2), st.dictionaries(st.text(max_size=2), st.integers(),
                                                         max_size=2),
)  # fmt: skip


@st.composite
def mutated_rows(draw: st.DrawFn, rows: list[dict[str, Any]]) -> Any:
    """Valid rows with up to three random edits: a value replaced, a key dropped or added,
    a row dropped or duplicated, the list replaced."""
    rows = copy.deepcopy(rows)
    for _ in range(draw(st.integers(0, 3))):
        op = draw(st.sampled_from(["set", "drop_key", "add_key", "drop_row", "dup_row", "swap"]))
        if not isinstance(rows, list) or not rows:
            break
        r = draw(st.sampled_from(rows))
        if op == "set":
            r[draw(st.sampled_from(sorted(r)))] = draw(_VALUES)
        elif op == "drop_key":
            r.pop(draw(st.sampled_from(sorted(r))))
        elif op == "add_key":
            r[draw(st.text(max_size=4))] = draw(_VALUES)
        elif op == "drop_row":
            rows.remove(r)
        elif op == "dup_row":
            rows.append(copy.deepcopy(r))
        else:
            rows = draw(_VALUES)
    return rows


@settings(
    max_examples=150 * (10 if os.environ.get("HYPOTHESIS_PROFILE") == "dev" else 1),
    suppress_health_check=[HealthCheck.function_scoped_fixture],
)
@given(data=st.data())
def test_random_rows_with_a_valid_fingerprint_are_merged_only_when_valid(
    config, finished, fingerprint, tmp_path_factory, data
) -> None:
    """Any rows under this sweep's fingerprint: the draw counts as done only if its rows are
    one per run, the draw's own, with every column of its type; then the table of all the
    done draws has exactly two rows per draw, and builds without error."""
    out = tmp_path_factory.mktemp("random") / "sweep"
    (out / "parts").mkdir(parents=True)
    good = {i: _part(finished, i) for i in range(N)}
    bad = data.draw(st.integers(0, N - 1))
    for i, part in good.items():
        if i == bad:
            part = {**part, "rows": data.draw(mutated_rows(part["rows"]))}
        (out / "parts" / f"draw_{i:06d}.json").write_text(json.dumps(part))
    done, foreign, damaged = SweepDirectory(out).scan(N, fingerprint, config)
    assert not foreign and sorted([*done, *damaged]) == list(range(N))
    rows = [r for i in sorted(done) for r in done[i]]
    table = rows_to_table(rows, config)
    assert table.num_rows == 2 * len(done)
    assert sorted(table.column("draw").to_pylist()) == sorted(2 * list(done))
    for i in done:
        assert check_rows(done[i], i, config) is None


def test_names_that_are_not_a_draws_part_are_left_alone(config, finished, fingerprint, tmp_path):
    out = tmp_path / "sweep"
    import shutil

    shutil.copytree(finished.out, out)
    for name in ("draw_-00001.json", "draw_1.json", "draw_x.json"):
        (out / "parts" / name).write_text("{}")
    done, foreign, damaged = SweepDirectory(out).scan(N, fingerprint, config)
    assert sorted(done) == list(range(N)) and not foreign and not damaged
