"""The feature-by-path matrix (docs/features.md) against what each path does, in both directions.

A "yes" runs the feature's scenario down the path and compares it with the single run (the single
run itself with the NumPy oracle); a "no" is refused in one line that names the feature and the
path; an "n/a" (the plant's feature on a path that is the law alone) is accepted.
"""

from __future__ import annotations

from pathlib import Path

import pytest

import quasivel as qv
from feature_paths import ACCEPTS, RUNNERS, TOLERANCE, scenario_with
from quasivel.features import FEATURES, PATHS, active, cell, matrix_markdown

ROOT = Path(__file__).resolve().parents[1]
#: Cybership II's published damping (the extra terms' scenario) is not dissipative everywhere: known.
pytestmark = pytest.mark.filterwarnings("ignore::quasivel.model.dissipativity.DampingWarning")
CELLS = [(p, f) for p in PATHS for f in FEATURES]
YES = [c for c in CELLS if cell(*c) == "yes"]
NO = [c for c in CELLS if cell(*c) == "no"]
NA = [c for c in CELLS if cell(*c) == "n/a"]


def test_docs_features_md_is_the_generated_matrix():
    text = (ROOT / "docs" / "features.md").read_text()
    assert matrix_markdown() in text, "docs/features.md: regenerate the table with `quasivel features`"


def test_the_cli_prints_the_matrix():
    from click.testing import CliRunner

    from quasivel.cli import main

    r = CliRunner().invoke(main, ["features"])
    assert r.exit_code == 0, r.output
    assert matrix_markdown() in r.output


@pytest.mark.parametrize("feature", list(FEATURES))
def test_each_features_scenario_has_it_on(feature):
    assert feature in active(scenario_with(feature))


def test_every_path_and_feature_has_a_cell():
    assert len(YES) + len(NO) + len(NA) == len(PATHS) * len(FEATURES)
    assert all(cell("run", f) == "yes" for f in FEATURES)


@pytest.mark.parametrize("path,feature", YES, ids=[f"{p}-{f}" for p, f in YES])
def test_a_carried_feature_gives_the_single_runs_result(path, feature, tmp_path):
    diff = RUNNERS[path](feature, tmp_path)
    print(f"{path} x {feature}: {diff:.2e} of the scale from the single run")
    assert diff <= TOLERANCE[path]


@pytest.mark.parametrize("path,feature", NO, ids=[f"{p}-{f}" for p, f in NO])
def test_a_feature_not_carried_is_refused_in_one_line_naming_it_and_the_path(path, feature, tmp_path):
    with pytest.raises(qv.QuasivelError) as exc:
        RUNNERS[path](feature, tmp_path)
    msg = str(exc.value)
    assert "\n" not in msg
    assert FEATURES[feature][0] in msg, msg
    assert PATHS[path] in msg, msg


@pytest.mark.parametrize("path,feature", NA, ids=[f"{p}-{f}" for p, f in NA])
def test_what_has_no_meaning_on_a_path_is_accepted_there(path, feature, tmp_path):
    """The plant's features on a path that is the law: accepted (the difference from the run is the
    plant's); another law on the certificate of (37): refused by the certificate's own rules."""
    others = [f for f in active(scenario_with(feature)) if cell(path, f) == "no"]
    if others:  # e.g. thruster dynamics come with thrusters, which the controller FMU does not carry
        with pytest.raises(qv.QuasivelError) as exc:
            ACCEPTS[path](feature, tmp_path)
        assert FEATURES[others[0]][0] in str(exc.value) and FEATURES[feature][0] not in str(exc.value)
    elif path == "certificate":
        with pytest.raises(qv.QuasivelError) as exc:
            RUNNERS[path](feature, tmp_path)
        assert "\n" not in str(exc.value)
    else:
        ACCEPTS[path](feature, tmp_path)
