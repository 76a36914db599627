"""fmu_src/quartic.c, solver version 2's event search, checked in C against brute force
(quartic_check.c) under AddressSanitizer and UndefinedBehaviorSanitizer: crossings of random
quartics and edges (counts and positions), the parity rule, polynomials on an edge (the
split budget), double roots touching an edge, and minima."""
from __future__ import annotations

import re
import subprocess

import pytest

import build_fmu

CHECK_PROGRAM = build_fmu.ROOT / "tests" / "fmu" / "quartic_check.c"
SANITIZERS = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all", "-fno-omit-frame-pointer"]
TRIALS = 2000


@pytest.fixture(scope="module")
def quartic_check(tmp_path_factory):
    return build_fmu.compile_c([build_fmu.SOURCE_DIR / "quartic.c", CHECK_PROGRAM],
                               tmp_path_factory.mktemp("quartic") / "quartic_check", [build_fmu.SOURCE_DIR],
                               shared=False, extra_flags=["-g", "-O1", *SANITIZERS])


@pytest.fixture(scope="module")
def report(quartic_check) -> dict[str, dict[str, float]]:
    """Each check's line, "name: key value key value ...", as {name: {key: value}}."""
    result = subprocess.run([str(quartic_check), str(TRIALS)], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr[-4000:]
    assert "runtime error" not in result.stderr and "AddressSanitizer" not in result.stderr
    lines = {}
    for line in result.stdout.splitlines():
        name, _, rest = line.rpartition(": ")
        if not name:
            continue
        words = rest.replace("per case", "per_case").split()
        lines[name] = {key: float(value) for key, value in zip(words[::2], words[1::2])}
    assert re.search(r"^failures 0$", result.stdout, re.MULTILINE)
    return lines


def test_crossings_of_random_quartics_match_a_dense_sampling(report):
    """Counts equal and each crossing within its sampling cell (1/16384 of the piece), where
    no extremum comes within 1e-7 of the edge; all but a few cases qualify."""
    line = report["random quartics against a sampling"]
    assert line["cases"] == TRIALS and line["failures"] == 0
    assert line["ambiguous"] <= 0.01 * TRIALS
    assert line["crossings"] > 0.5 * TRIALS


def test_crossings_of_quartics_with_known_roots_are_the_roots(report):
    """Built from roots (some complex pairs): the roots inside the piece, to 1e-9, and the
    membership between them alternating."""
    line = report["quartics of known roots"]
    assert line["cases"] >= 0.9 * TRIALS and line["crossings"] > 0.5 * TRIALS and line["failures"] == 0


def test_the_count_has_the_parity_of_the_ends_memberships(report):
    """Checked on every call of every check; here also with the ends' memberships given on
    the other side of the edge than the polynomial's own end values."""
    assert report["parity rule"]["cases"] > 50 and report["parity rule"]["failures"] == 0


def test_a_polynomial_on_the_edge_ends_the_search_at_once(report):
    """A constant exactly on the edge (and polynomials within rounding of it) leaves every
    Bernstein range on the edge: without the split budget the search would subdivide to
    depth 40, 2^40 intervals. With it each call is about 35 us under the sanitizers."""
    line = report["hugging the edge"]
    assert line["cases"] > 8000 and line["failures"] == 0
    assert line["per_case"] < 1e-3


def test_a_double_root_touching_the_edge_gives_an_even_count_at_the_root(report):
    """A touch is no crossing, or a pair within 1e-6 of the root (rounding dips p across
    the edge there: nearly every touch does)."""
    line = report["double roots"]
    assert line["cases"] == 3 * TRIALS + 3 and line["failures"] == 0


def test_minimum_matches_a_refined_sampling(report):
    """To 1e-11 of the value's scale (measured: under 1e-12), never below the true minimum,
    and min(best, ...) of the best it is given."""
    line = report["minima"]
    assert line["cases"] == TRIALS // 4 and line["failures"] == 0 and line["worst"] < 1e-11


def test_a_touch_within_rounding_does_not_hide_other_crossings(quartic_check):
    """p = edge + (x - 0.2)^2 (x - 0.8)(x - 0.9): the search must still find 0.8 and 0.9 (the
    search stops dividing where the polynomial is flat within rounding, so the touch at 0.2
    cannot spend its split budget)."""
    result = subprocess.run([str(quartic_check), "touch"], capture_output=True, text=True, timeout=60)
    assert "failures" in result.stdout, result.stderr
    assert result.returncode == 0, result.stdout
