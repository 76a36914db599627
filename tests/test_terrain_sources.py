"""Terrain sources: the paper's tables unchanged, ISO 8608 roads on their class's line, a
measured profile ridden from each seed's offset; their config keys, the terrain command,
the shipped examples, and a study that rides the configured terrain."""
from __future__ import annotations

import hashlib
import tomllib
from pathlib import Path

import numpy as np
import pytest
from scipy.signal import welch

from orchestrator.study import config
from orchestrator import cli, terrain
from orchestrator.terrain import iso8608, measured

ROOT = Path(__file__).resolve().parent.parent
TRAIL = ROOT / "examples" / "trail_profile.csv"


def iso(iso_class="", **settings) -> terrain.TerrainSpec:
    return terrain.TerrainSpec(source="iso8608", iso_class=iso_class, **settings)


def profile_spec(path, **settings) -> terrain.TerrainSpec:
    return terrain.TerrainSpec(source="profile", profile_file=str(path), **settings)


def write_profile(path: Path, distance, height, header="distance,height\n") -> Path:
    path.write_text(header + "".join(f"{d!r},{h!r}\n" for d, h in zip(distance, height)))
    return path


def run_cli(capsys, *argv) -> tuple[int, str, list[str]]:
    """Exit status, stdout and stderr lines of the command line, run in this process."""
    try:
        status = cli.main([str(a) for a in argv])
    except SystemExit as exit_:                 # argparse's usage errors
        status = exit_.code
    captured = capsys.readouterr()
    return status, captured.out, captured.err.splitlines()


# ---------------------------------------------------------------------------- paper

def sha256(values: np.ndarray) -> str:
    return hashlib.sha256(np.ascontiguousarray(values, dtype=np.float64).tobytes()).hexdigest()


# Recorded from the implementation before there were terrain sources. The paper source runs
# the same code on the same numpy Generator stream (default_rng(seed).normal), so its tables
# are the same bytes; this is not a comparison across libraries or numpy versions' streams.
PAPER_TIME_SHA256 = "fbd96371a45e5238a871725428c366a44b0f80b02bf4bc463f13378165f1777d"
PAPER_HEIGHT_SHA256 = {
    1: "8da470b50eab79e0ac3f2a72f9864672859338b9401ac5e93436dd1c7a558ea7",
    2: "b766b74e407715d8209c9f986b1cd88ddb1062dc759f27ba6eec22641c6c9890",
    7: "85d987aec1bc845d6990ba80f26b168a89395bcc2771e7d32cf5eefe987ab465",
    20: "2523e2affa552d649e2224033074d7abc8d9ef932004ecefca47cc41c9797a71",
}


VERSION_1 = terrain.TerrainSpec(table_version=1)      # the tables of solver version 1's studies


@pytest.mark.parametrize("seed", sorted(PAPER_HEIGHT_SHA256))
def test_paper_is_the_default_and_its_version_1_tables_are_unchanged(seed):
    assert terrain.TerrainSpec().source == "paper"
    time, height = terrain.table(seed, VERSION_1)
    assert sha256(time) == PAPER_TIME_SHA256
    assert sha256(height) == PAPER_HEIGHT_SHA256[seed]


def test_version_2_tables_have_decimal_times_and_the_same_heights():
    time_1, height_1 = terrain.table(3, VERSION_1)
    time_2, height_2 = terrain.table(3)
    assert sha256(height_2) == sha256(height_1)
    assert np.count_nonzero(time_1 != time_2) > 1000          # 0.009000000000000001 and the like
    assert (np.abs(time_1 - time_2) <= np.spacing(time_2)).all()           # at most one ulp apart
    assert all(len(repr(t).split(".")[1]) <= 3 for t in time_2.tolist())    # 0.003, ...
    assert [repr(t) for t in time_2[[0, 9, 2500, -1]].tolist()] == ["0.0", "0.009", "2.5", "10.0"]


def test_paper_at_another_speed_and_its_folder_are_unchanged():
    height = terrain.table(5, terrain.TerrainSpec(speed=3.0, duration=2.0))[1]
    assert sha256(height) == "98a917dcfdbea07c83a95c0cba4a2171fc4eed038d08b0e33fbe340089709b1e"
    assert terrain.spec_key(VERSION_1) == "terrain-1e908bb20317"   # version 1's caches stay valid
    assert terrain.spec_key(terrain.TerrainSpec()) != terrain.spec_key(VERSION_1)


def test_the_default_config_rides_the_paper_terrain():
    assert config.settings_of(config.load(None)).terrain == terrain.TerrainSpec()


# ---------------------------------------------------------------------------- ISO 8608

def fitted_psd(spec: terrain.TerrainSpec, seed: int = 1) -> tuple[float, float]:
    """Slope of log PSD against log n in 0.05-2 cycles/m, and the fitted Gd(n0), from the
    table the FMU gets, read in space (x = speed * t)."""
    height = terrain.table(seed, spec)[1]
    n, psd = welch(height, fs=1.0 / (spec.speed * spec.table_step), nperseg=2 ** 14, detrend="linear")
    band = (n >= 0.05) & (n <= 2.0)
    slope, intercept = np.polyfit(np.log10(n[band]), np.log10(psd[band]), 1)
    return slope, 10 ** (intercept + slope * np.log10(iso8608.N0))


KILOMETRE = {"speed": 10.0, "duration": 100.0}


@pytest.mark.parametrize("iso_class, waviness", [("C", 2.0), ("E", 2.0), ("D", 1.5), ("D", 3.0)])
@pytest.mark.parametrize("seed", [1, 2])
def test_iso_roads_follow_their_class_line(iso_class, waviness, seed):
    slope, gd = fitted_psd(iso(iso_class, waviness=waviness, **KILOMETRE), seed)
    assert slope == pytest.approx(-waviness, abs=0.2)
    assert iso8608.class_of(gd) == iso_class, f"Gd(n0) {gd:.3g} m^3"


def test_gd_n0_overrides_the_class():
    spec = iso("C", gd_n0=4096e-6, **KILOMETRE)
    assert iso8608.class_of(fitted_psd(spec)[1]) == "E"
    assert terrain.spec_key(spec) == terrain.spec_key(iso("E", **KILOMETRE))   # the same road


def test_class_bands_and_means():
    assert [iso8608.CLASSES[c] for c in "AH"] == pytest.approx([16e-6, 262144e-6])
    cases = {1e-9: "A", 31.9e-6: "A", 32e-6: "B", 256e-6: "C", 511e-6: "C", 512e-6: "D",
             131071e-6: "G", 131072e-6: "H", 1.0: "H"}
    assert {gd: iso8608.class_of(gd) for gd in cases} == cases


def test_iso_road_is_the_same_road_at_any_speed():
    """Generated in space: 6 m/s passes in 5 s where 3 m/s passes in 10 s."""
    slow = terrain.table(4, iso("D", speed=3.0))[1]
    fast = terrain.table(4, iso("D", speed=6.0))[1]
    assert slow[0] == fast[0] == 0.0
    assert np.allclose(fast[:5001], slow[::2], rtol=0, atol=1e-12)
    assert not np.allclose(fast[5001:], 0.0)


def test_iso_seeds_are_fixed_and_distinct():
    a, b, c = (terrain.table(seed, iso("D"))[1] for seed in (5, 5, 6))
    assert np.array_equal(a, b) and not np.allclose(a, c)


def test_iso_folder_follows_the_road():
    keys = {terrain.spec_key(spec) for spec in
            (terrain.TerrainSpec(), iso("C"), iso("D"), iso("D", waviness=2.5), iso("D", speed=4.0))}
    assert len(keys) == 5


def test_iso_table_is_the_decimated_profile():
    time, height = terrain.table(2, iso("E", duration=1.0))
    full_time, full_height = terrain.profile(2, iso("E", duration=1.0))
    assert time.size == 1001 and np.array_equal(height, full_height[::10])


# ---------------------------------------------------------------------------- measured profile

def test_profile_is_resampled_at_the_riding_speed(tmp_path):
    """Linear interpolation between the rows, relative to the height at the start."""
    path = write_profile(tmp_path / "p.csv", [0.0, 40.0, 100.0, 300.0], [5.0, 9.0, 3.0, 3.0])
    spec = profile_spec(path, speed=4.0)
    for seed in (1, 2, 3):
        start = measured.start_offset(seed, spec)
        time, height = terrain.table(seed, spec)
        expected = np.interp(start + 4.0 * time, [0, 40, 100, 300], [5, 9, 3, 3]) - np.interp(start, [0, 40, 100, 300], [5, 9, 3, 3])
        assert height[0] == 0.0
        assert np.allclose(height, expected, rtol=0, atol=1e-12)


def test_twenty_seeds_start_at_distinct_offsets_that_fit(tmp_path):
    path = write_profile(tmp_path / "p.csv", [100.0, 700.0], [0.0, 6.0])    # need not start at 0
    spec = profile_spec(path)
    free = 600.0 - 50.0
    offsets = np.array([measured.start_offset(seed, spec) for seed in range(1, 21)])
    assert offsets[0] == 0.0
    assert offsets.min() >= 0.0 and offsets.max() <= free
    assert np.diff(np.sort(offsets)).min() > 0.034 * free
    heights = terrain.table(20, spec)[1]
    assert heights[-1] == pytest.approx(0.01 * 50.0)                       # 1 % grade over the run
    rescore = [measured.start_offset(seed, spec) for seed in range(101, 121)]  # compare's fresh seeds
    assert max(rescore) <= free and len(set(rescore)) == 20


def test_profile_shorter_than_a_run_says_how_long_it_must_be(tmp_path):
    path = write_profile(tmp_path / "short.csv", [0.0, 20.0, 40.0], [0.0, 0.1, 0.0])
    with pytest.raises(ValueError, match=r"covers 40 m, but a run of 10 s at 5 m/s needs 50 m: give a "
                                         r"profile at least 50 m long"):
        profile_spec(path)
    profile_spec(path, speed=4.0)            # 40 m: fits exactly


@pytest.mark.parametrize("body, line, message", [
    ("distance,height\n0,0\n1,abc\n", 3, "height 'abc' is not a number"),
    ("0,0\n1,1\nx,2\n", 3, "distance 'x' is not a number"),
    ("0,0\n1,nan\n", 2, "height 'nan' is not a finite number"),
    ("0,0\ninf,1\n", 2, "distance 'inf' is not a finite number"),
    ("0,0\n2,1\n2,3\n", 3, "distance 2 m does not increase on the previous row's 2 m"),
    ("0,0\n2,1\n1,3\n", 3, "distance 1 m does not increase on the previous row's 2 m"),
    ("# made up\n0,0\n1,1,1\n", 3, "expected 2 fields distance,height, got 3"),
    ("0,0\n1\n", 2, "expected 2 fields distance,height, got 1"),
    ("0,0\n1,1\ndistance,height\n", 3, "distance 'distance' is not a number"),
])
def test_malformed_profile_names_the_file_and_line(tmp_path, body, line, message):
    path = tmp_path / "bad.csv"
    path.write_text(body)
    with pytest.raises(ValueError) as error:
        terrain.read_profile(str(path))
    assert str(error.value) == f"'{path}' line {line}: {message}"


@pytest.mark.parametrize("body", ["distance,height\n", "distance,height\n0,0\n", "# nothing\n\n"])
def test_profile_needs_two_rows(tmp_path, body):
    path = tmp_path / "few.csv"
    path.write_text(body)
    with pytest.raises(ValueError, match=f"profile '{path}' has [01] rows? of distance,height; it needs at least 2"):
        terrain.read_profile(str(path))


def test_comments_blank_lines_and_a_header_are_allowed(tmp_path):
    path = tmp_path / "p.csv"
    path.write_text("\ufeff# from a GPS track\n\ndistance , height\r\n0, 1\r\n# a note\r\n2.5,1.5\r\n\r\n")
    distance, height = terrain.read_profile(str(path))
    assert distance.tolist() == [0.0, 2.5] and height.tolist() == [1.0, 1.5]


def test_edited_profile_gets_new_tables(tmp_path):
    path = write_profile(tmp_path / "p.csv", [0.0, 100.0], [0.0, 1.0])
    before = terrain.spec_key(profile_spec(path))
    write_profile(path, [0.0, 100.0], [0.0, 2.0])
    after = terrain.spec_key(profile_spec(path))
    assert before != after
    assert terrain.table(1, profile_spec(path))[1][-1] == pytest.approx(2.0 * 50 / 100)  # re-read


def test_missing_profile(tmp_path):
    with pytest.raises(ValueError, match=f"terrain.profile_file: profile '{tmp_path / 'no.csv'}' does not exist"):
        profile_spec(tmp_path / "no.csv")


# ---------------------------------------------------------------------------- config

def config_error(tmp_path, text: str) -> str:
    path = tmp_path / "study.toml"
    path.write_text(text)
    with pytest.raises(config.ConfigError) as error:
        config.load(path)
    return str(error.value)


@pytest.mark.parametrize("terrain_section, message", [
    ('source = "lidar"', "terrain.source = 'lidar' is not allowed; choose one of paper, iso8608, profile"),
    ('source = "iso8608"\niso_class = "Z"', "terrain.iso_class = 'Z' is not allowed; choose one of A, B, C"),
    ('source = "iso8608"\niso_class = "c"', "terrain.iso_class = 'c' is not allowed"),
    ('source = "iso8608"\niso_class = "C"\nwaviness = 0', "terrain.waviness must be > 0, got 0"),
    ('source = "iso8608"\niso_class = "C"\nwaviness = -2.0', "terrain.waviness must be > 0, got -2.0"),
    ('source = "iso8608"\ngd_n0 = -1e-6', "terrain.gd_n0 must be >= 0, got -1e-06"),
    ('source = "iso8608"\ngd_n0 = nan', "terrain.gd_n0 must be finite"),
    ('source = "iso8608"', "terrain.source = 'iso8608' needs terrain.iso_class (A to H) or terrain.gd_n0"),
    ('iso_class = "C"', "terrain.iso_class and terrain.gd_n0 describe an ISO 8608 road: set source = 'iso8608'"),
    ('source = "iso8608"\niso_class = "C"\nspeed = 0', "terrain.speed must be > 0, got 0"),
    ('source = "iso8608"\niso_class = "C"\nspeed = -5.0', "terrain.speed must be > 0, got -5.0"),
    ('source = "profile"', "terrain.source = 'profile' needs terrain.profile_file"),
    ('profile_file = 5', "terrain.profile_file must be a string, got 5"),
])
def test_bad_terrain_settings_name_the_key(tmp_path, terrain_section, message):
    assert message in config_error(tmp_path, f"[terrain]\n{terrain_section}\n")


def test_bad_profile_files_name_the_key_the_file_and_the_line(tmp_path):
    missing = tmp_path / "missing.csv"
    assert config_error(tmp_path, f'[terrain]\nsource = "profile"\nprofile_file = "{missing}"\n') == \
        f"terrain.profile_file: profile '{missing}' does not exist"
    bad = tmp_path / "bad.csv"
    bad.write_text("distance,height\n0,0\n1,x\n")
    assert config_error(tmp_path, f'[terrain]\nsource = "profile"\nprofile_file = "{bad}"\n') == \
        f"terrain.profile_file: '{bad}' line 3: height 'x' is not a number"
    short = write_profile(tmp_path / "short.csv", [0.0, 30.0], [0.0, 0.0])
    message = config_error(tmp_path, f'[terrain]\nsource = "profile"\nprofile_file = "{short}"\n'
                                     f'[evaluation]\nduration = 8.0\n')
    assert message.startswith(f"terrain.profile_file: profile '{short}' covers 30 m, but a run of 8 s at "
                              f"5 m/s needs 40 m")


def test_relative_profile_file_is_saved_absolute_and_resumes_from_anywhere(tmp_path, monkeypatch):
    (tmp_path / "trails").mkdir()
    write_profile(tmp_path / "trails" / "p.csv", [0.0, 80.0], [0.0, 1.0])
    monkeypatch.chdir(tmp_path)
    c = config.load(None, {"terrain.source": "profile", "terrain.profile_file": "trails/p.csv"})
    assert c["terrain"]["profile_file"] == str(tmp_path / "trails" / "p.csv")
    saved = config.save(c, tmp_path / "config.toml")
    monkeypatch.chdir(tmp_path / "trails")
    assert config.load(saved) == c
    assert config.settings_of(c).terrain.profile_file == str(tmp_path / "trails" / "p.csv")


def test_iso_config_round_trips_and_builds_its_spec():
    c = config.load(ROOT / "configs" / "iso-class-e.toml")
    assert config.resolve(tomllib.loads(config.to_toml(c))) == c
    spec = config.settings_of(c).terrain
    assert (spec.source, spec.iso_class, spec.waviness, spec.speed) == ("iso8608", "E", 2.0, 5.0)


def test_a_bad_terrain_stops_run_before_anything_runs(capsys, tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(f'[study]\noutput_dir = "{tmp_path / "out"}"\n[terrain]\nsource = "iso8608"\niso_class = "J"\n')
    status, _, lines = run_cli(capsys, "run", "--config", path)
    assert status == 2 and lines == ["error: terrain.iso_class = 'J' is not allowed; choose one of "
                                     "A, B, C, D, E, F, G, H"]
    assert not (tmp_path / "out").exists()


# ---------------------------------------------------------------------------- the terrain command

def test_terrain_command_writes_an_iso_table(capsys, tmp_path):
    out = tmp_path / "d.csv"
    status, printed, _ = run_cli(capsys, "terrain", "--source", "iso8608", "--class", "D", "--speed", "5",
                                 "--duration", "10", "--seed", "3", "--out", out)
    assert status == 0 and printed.startswith("seed 3, ISO 8608 class D road (Gd(n0) 1024e-6 m^3, w 2): 10001 rows")
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert data.shape == (10001, 2)
    assert np.array_equal(data[:, 1], terrain.table(3, iso("D"))[1])


def test_terrain_command_rides_a_profile(capsys, tmp_path):
    out = tmp_path / "t.csv"
    status, printed, _ = run_cli(capsys, "terrain", "--profile-file", TRAIL, "--seed", "2", "--duration", "4",
                                 "--out", out)
    assert status == 0 and "profile trail_profile.csv from " in printed
    data = np.loadtxt(out, delimiter=",", skiprows=1)
    assert np.array_equal(data[:, 1], terrain.table(2, profile_spec(TRAIL, duration=4.0))[1])


def test_terrain_command_keeps_the_paper_by_default(capsys, tmp_path):
    out = tmp_path / "p.csv"
    assert run_cli(capsys, "terrain", "--seed", "7", "--out", out)[0] == 0
    assert sha256(np.loadtxt(out, delimiter=",", skiprows=1)[:, 1]) == PAPER_HEIGHT_SHA256[7]


@pytest.mark.parametrize("arguments, message", [
    (["--source", "iso8608", "--class", "J"], "error: argument --class: invalid choice: 'J'"),
    (["--source", "iso8608", "--class", "C", "--waviness", "0"], "error: argument --waviness: must be a finite number > 0"),
    (["--source", "iso8608"], "error: terrain.source = 'iso8608' needs terrain.iso_class"),
    (["--class", "C", "--profile-file", "x.csv"], "error: terrain.iso_class and terrain.gd_n0 describe"),
])
def test_terrain_command_errors_are_one_line(capsys, tmp_path, arguments, message):
    status, _, lines = run_cli(capsys, "terrain", "--seed", "1", "--out", tmp_path / "t.csv", *arguments)
    assert status == 2 and len(lines) == 1 and lines[0].startswith(message), lines
    assert not (tmp_path / "t.csv").exists()


def test_terrain_command_profile_errors_name_the_line_and_the_length(capsys, tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("0,0\n1,1\n1,2\n")
    status, _, lines = run_cli(capsys, "terrain", "--seed", "1", "--out", tmp_path / "t.csv", "--profile-file", bad)
    assert status == 2 and lines == [f"error: terrain.profile_file: '{bad}' line 3: distance 1 m does not "
                                     f"increase on the previous row's 1 m"]
    status, _, lines = run_cli(capsys, "terrain", "--seed", "1", "--out", tmp_path / "t.csv",
                               "--profile-file", TRAIL, "--speed", "10", "--duration", "100")
    assert status == 2 and "covers 800 m, but a run of 100 s at 10 m/s needs 1000 m" in lines[0]


# ---------------------------------------------------------------------------- shipped examples

def test_shipped_iso_configs():
    for letter in "CE":
        c = config.load(ROOT / "configs" / f"iso-class-{letter.lower()}.toml")
        assert c["study"]["name"] == f"iso-class-{letter.lower()}"
        assert (c["terrain"]["source"], c["terrain"]["iso_class"]) == ("iso8608", letter)


def test_example_trail_profile_fits_twenty_seeds_at_distinct_offsets(monkeypatch):
    monkeypatch.chdir(ROOT)                      # the config's profile_file is relative to the root
    spec = config.settings_of(config.load(ROOT / "configs" / "trail-profile.toml")).terrain
    assert Path(spec.profile_file) == TRAIL
    assert TRAIL.read_text().startswith("# Synthetic trail profile, not a measurement")
    distance, _ = terrain.read_profile(str(TRAIL))
    assert distance[-1] - distance[0] >= 600.0
    offsets = np.sort([measured.start_offset(seed, spec) for seed in range(1, 21)])
    assert np.diff(offsets).min() > 10.0                # metres apart
    assert offsets[-1] + spec.speed * spec.duration <= distance[-1]


# ---------------------------------------------------------------------------- a study on it

@pytest.mark.slow
def test_run_rides_the_configured_terrain(capsys, tmp_path, fmu_path):
    small = config.load(None, {"study.name": "small", "study.output_dir": str(tmp_path / "results"),
                               "study.budget": 4, "study.optimizers": ["gps"], "study.weightings": [[0.5, 0.5]],
                               "study.fmu": str(fmu_path), "study.workers": 1, "evaluation.seeds": [1, 2],
                               "evaluation.duration": 1.0, "terrain.source": "iso8608", "terrain.iso_class": "D"})
    path = config.save(small, tmp_path / "small.toml")
    status, _, lines = run_cli(capsys, "run", "--config", path, "--no-progress")
    assert status == 0, lines
    folder = tmp_path / "results" / "small" / "terrain" / terrain.spec_key(iso("D", duration=1.0))
    table = np.loadtxt(folder / "seed_0002.csv", delimiter=",", skiprows=1)
    assert np.array_equal(table[:, 1], terrain.table(2, iso("D", duration=1.0))[1])
    resumed = config.load(tmp_path / "results" / "small" / "config.toml")
    assert config.settings_of(resumed).terrain == iso("D", duration=1.0)
