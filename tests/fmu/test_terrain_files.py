"""Terrain files and resource URIs the FMU must refuse cleanly or read correctly: devices,
FIFOs, oversize files, byte-order marks, NUL bytes, CRLF, non-finite values and slopes,
header rules, a German host locale, a table edited on disk, malformed file URIs."""
from __future__ import annotations

import ctypes
import json
import os
import shutil
import struct
import subprocess
import sys
import textwrap

import pytest

import build_fmu

from .fmi_helpers import ERROR, OK, call

# A guard against regressions that hang (reading /dev/zero, opening a FIFO), not a timing test.
HANG_GUARD = 120

# Runs the FMU in a child process: python -c CHILD FMU_PATH DIRECTORY TERRAIN_FILE [LOCALE]
CHILD = textwrap.dedent("""
    import json, locale, sys
    sys.path.insert(0, sys.argv[1])
    from tests.fmu.fmi_helpers import Unzipped
    fmu, directory, terrain_file = sys.argv[2:5]
    if len(sys.argv) > 5:
        locale.setlocale(locale.LC_ALL, sys.argv[5])
    decimal_point = locale.localeconv()["decimal_point"]
    inst = Unzipped(fmu, directory).instance()
    status = inst.start(terrain_file=terrain_file)
    height = None
    if status == 0 and inst.step(0.0, 0.25) == 0:
        height = inst.get("yg")
    print(json.dumps({"status": status, "log": inst.log_text(), "yg": height,
                      "decimal_point": decimal_point,
                      "decimal_point_after": locale.localeconv()["decimal_point"]}))
""")


def start_in_child(fmu_path, directory, terrain_file, locale_name=None, env=None):
    """Start the FMU on terrain_file in a child process; its status, log and yg at 0.25 s."""
    command = [sys.executable, "-c", CHILD, str(build_fmu.ROOT), str(fmu_path), str(directory),
               str(terrain_file), *([locale_name] if locale_name else [])]
    result = subprocess.run(command, capture_output=True, text=True, timeout=HANG_GUARD,
                            env={**os.environ, **(env or {})})
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.splitlines()[-1])


def start_on(instance, tmp_path, content: bytes):
    """A fresh instance started on a table with these bytes; (status, instance)."""
    path = tmp_path / "terrain.csv"
    path.write_bytes(content)
    inst = instance()
    return inst.start(terrain_file=str(path)), inst


# ---- Only regular files of bounded size ---------------------------------------------------

def test_a_device_is_refused_not_read_forever(fmu_path, tmp_path):
    outcome = start_in_child(fmu_path, tmp_path / "unzipped", "/dev/zero")
    assert outcome["status"] == ERROR
    assert "'/dev/zero' is not a regular file" in outcome["log"]


def test_a_fifo_is_refused_without_blocking(fmu_path, tmp_path):
    fifo = tmp_path / "terrain.fifo"
    os.mkfifo(fifo)
    outcome = start_in_child(fmu_path, tmp_path / "unzipped", fifo)
    assert outcome["status"] == ERROR
    assert f"'{fifo}' is not a regular file" in outcome["log"]


def test_a_directory_is_refused(instance, tmp_path):
    inst = instance()
    assert inst.start(terrain_file=str(tmp_path)) == ERROR
    assert f"'{tmp_path}' is not a regular file" in inst.log_text()


def test_an_oversize_file_is_refused_unread(instance, tmp_path):
    path = tmp_path / "huge.csv"
    with open(path, "wb") as file:                           # sparse: no disk space used
        file.truncate(64 * 1024 * 1024 + 1)
    inst = instance()
    assert inst.start(terrain_file=str(path)) == ERROR
    assert f"'{path}' is 67108865 bytes, over the limit of 64 MiB" in inst.log_text()


# ---- Text encoding: BOM, CRLF, NUL -------------------------------------------------------

@pytest.mark.parametrize("content", [b"\xef\xbb\xbf0,1\n10,0\n", b"time,y_ground\r\n0,1\r\n10,0\r\n"],
                         ids=["bom_before_a_data_row_keeps_the_row", "crlf_line_ends"])
def test_accepted_encodings_read_the_table(instance, tmp_path, content):
    status, inst = start_on(instance, tmp_path, content)
    assert status == OK, inst.log_text()
    assert inst.step(0.0, 1.0) == OK
    assert inst.get("yg") == pytest.approx(0.9)


def test_a_bom_before_a_header_is_accepted(instance, tmp_path):
    status, inst = start_on(instance, tmp_path, b"\xef\xbb\xbftime,y_ground\n0,1\n10,0\n")
    assert status == OK, inst.log_text()


def test_a_bom_inside_the_file_is_an_error_naming_the_line(instance, tmp_path):
    status, inst = start_on(instance, tmp_path, b"0,0\n\xef\xbb\xbf1,1\n2,2\n")
    assert status == ERROR
    assert "line 2: a UTF-8 byte-order mark is allowed only at the start" in inst.log_text()


def test_a_nul_byte_is_an_error_naming_the_line(instance, tmp_path):
    status, inst = start_on(instance, tmp_path, b"0,0\n1,1\x00,garbage\n2,2\n")
    assert status == ERROR
    assert "line 2: NUL byte at column 4" in inst.log_text()


def test_a_long_binary_line_is_named_by_its_nul_byte_not_its_length(instance, tmp_path):
    """A UTF-16 or binary file has long 'lines' full of NULs: the NUL is the problem to name."""
    status, inst = start_on(instance, tmp_path, b"0,0\n" + b"1\x00," * 200 + b"\n2,2\n")
    assert status == ERROR
    assert "line 2: NUL byte at column 2" in inst.log_text() and "longer than" not in inst.log_text()


def test_a_carriage_return_inside_a_line_does_not_hide_the_rest(instance, tmp_path):
    status, inst = start_on(instance, tmp_path, b"0,0\r\n1,1\r5\r\n2,2\r\n")
    assert status == ERROR
    assert "line 2: expected two finite numbers" in inst.log_text()


# ---- Header rule and finiteness -----------------------------------------------------------

@pytest.mark.parametrize("first_line", [b"nan,0", b"inf,0", b"0,-inf", b"1e999,0"])
def test_a_non_finite_first_row_is_an_error_not_a_header(instance, tmp_path, first_line):
    status, inst = start_on(instance, tmp_path, first_line + b"\n1,1\n2,2\n")
    assert status == ERROR
    assert "line 1: expected two finite numbers" in inst.log_text()
    assert "non-finite" in inst.log_text()


@pytest.mark.parametrize("first_line", [b"abc,0", b"0,abc", b"time,0.5"])
def test_a_first_line_with_a_numeric_field_is_data_not_a_header(instance, tmp_path, first_line):
    status, inst = start_on(instance, tmp_path, first_line + b"\n1,1\n2,2\n")
    assert status == ERROR
    assert "line 1: expected two finite numbers" in inst.log_text()


@pytest.mark.parametrize("header", [b"time,y_ground", b"t [s] , height [m]", b"time;y_ground"])
def test_a_first_line_without_numeric_fields_is_a_header(instance, tmp_path, header):
    status, inst = start_on(instance, tmp_path, header + b"\n0,1\n10,0\n")
    assert status == OK, inst.log_text()


def test_a_header_is_only_allowed_on_the_first_line(instance, tmp_path):
    status, inst = start_on(instance, tmp_path, b"0,0\ntime,y_ground\n1,1\n")
    assert status == ERROR
    assert "line 2: expected two finite numbers" in inst.log_text()


@pytest.mark.parametrize("content, what", [
    (b"0,0\n1e-300,1e10\n", "slope"),                        # finite rows, infinite slope
    (b"-1e308,0\n1e308,0\n", "time span"),                    # finite times, infinite span
    (b"0,-1e308\n1,1e308\n", "slope"),                        # finite heights, infinite rise
])
def test_a_non_finite_slope_or_span_is_an_error_naming_the_line(instance, tmp_path, content, what):
    status, inst = start_on(instance, tmp_path, content)
    assert status == ERROR
    assert "line 2: the segment from the previous row has a non-finite time span or slope" in inst.log_text()


# ---- Locale -------------------------------------------------------------------------------

@pytest.fixture(scope="session")
def german_locale(tmp_path_factory):
    """A de_DE.UTF-8 locale compiled into a private directory: (LOCPATH, locale name)."""
    localedef = shutil.which("localedef")
    if localedef is None:
        pytest.fail("localedef is missing: install the C library's locale tools "
                    "(Debian: apt-get install -y locales)")
    directory = tmp_path_factory.mktemp("locales")
    result = subprocess.run([localedef, "-i", "de_DE", "-f", "UTF-8", str(directory / "de_DE.UTF-8")],
                            capture_output=True, text=True)
    if result.returncode not in (0, 1) or not (directory / "de_DE.UTF-8" / "LC_NUMERIC").is_file():
        pytest.fail(f"localedef could not build de_DE.UTF-8 (Debian: apt-get install -y locales):\n"
                    f"{result.stderr}")
    return str(directory), "de_DE.UTF-8"


@pytest.mark.slow
def test_numbers_parse_the_same_under_a_german_host_locale(fmu_path, tmp_path, german_locale):
    locpath, name = german_locale
    table = tmp_path / "terrain.csv"
    table.write_text("time,y_ground\n0,0\n0.5,0.25\n1.5e0,1\n")
    outcome = start_in_child(fmu_path, tmp_path / "unzipped", table, name, env={"LOCPATH": locpath})
    assert outcome["decimal_point"] == ","                   # the host locale really is German
    assert outcome["status"] == OK, outcome["log"]
    assert outcome["yg"] == pytest.approx(0.125)
    assert outcome["decimal_point_after"] == ","             # and the FMU left it as it was


# ---- Re-reading a table that changed on disk ----------------------------------------------

def test_an_edited_table_is_read_again(instance, tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time,y_ground\n0,0\n10,-1\n")
    inst = instance()
    assert inst.start(terrain_file=str(path)) == OK
    path.write_text("time,y_ground\n0,0\n10,2\n")            # same name and size, new contents
    assert call(inst.slave.reset) == OK
    assert inst.start(terrain_file=str(path)) == OK
    assert inst.step(0.0, 1.0) == OK
    assert inst.get("yg") == pytest.approx(0.2)


def test_an_edited_table_that_became_malformed_is_an_error(instance, tmp_path):
    path = tmp_path / "t.csv"
    path.write_text("time,y_ground\n0,0\n10,-1\n")
    inst = instance()
    assert inst.start(terrain_file=str(path)) == OK
    path.write_text("time,y_ground\n0,0\n10,oops\n")
    assert call(inst.slave.reset) == OK
    assert inst.start(terrain_file=str(path)) == ERROR
    assert "line 3: expected two finite numbers" in inst.log_text()


# ---- The parser and its checksum, directly ------------------------------------------------

class TerrainTable(ctypes.Structure):
    _fields_ = [("n", ctypes.c_size_t), ("time", ctypes.POINTER(ctypes.c_double)),
                ("height", ctypes.POINTER(ctypes.c_double)), ("checksum", ctypes.c_uint64)]


@pytest.fixture(scope="module")
def parser(tmp_path_factory):
    """terrain_table.c alone as a shared library: parse(bytes) -> (status, rows, checksum, message)."""
    directory = tmp_path_factory.mktemp("parser")
    library = ctypes.CDLL(str(build_fmu.compile_c([build_fmu.SOURCE_DIR / "terrain_table.c"],
                                                  directory / "terrain_table.so", [build_fmu.SOURCE_DIR],
                                                  shared=True)))
    libc = ctypes.CDLL(None)
    allocate = ctypes.CFUNCTYPE(ctypes.c_void_p, ctypes.c_size_t, ctypes.c_size_t)(("calloc", libc))
    release = ctypes.CFUNCTYPE(None, ctypes.c_void_p)(("free", libc))
    library.terrain_table_parse.argtypes = [ctypes.POINTER(TerrainTable), ctypes.c_char_p, ctypes.c_size_t,
                                            ctypes.c_char_p, type(allocate), type(release),
                                            ctypes.c_char_p, ctypes.c_size_t]

    def parse(content: bytes):
        table, message = TerrainTable(), ctypes.create_string_buffer(512)
        status = library.terrain_table_parse(ctypes.byref(table), content, len(content), b"t",
                                             allocate, release, message, len(message))
        rows = [(table.time[i], table.height[i]) for i in range(table.n)]
        checksum = table.checksum
        if status == 0:
            library.terrain_table_free(ctypes.byref(table), release)
        return status, rows, checksum, message.value.decode()

    return parse


def fnv1a(data: bytes) -> int:
    value = 14695981039346656037
    for byte in data:
        value = ((value ^ byte) * 1099511628211) % 2**64
    return value


def test_the_checksum_is_fnv1a_of_the_row_count_and_the_parsed_doubles(parser):
    status, rows, checksum, _ = parser(b"time,y_ground\n0,0\n0.5,-0.25\n1,0.125\n")
    assert status == 0 and rows == [(0.0, 0.0), (0.5, -0.25), (1.0, 0.125)]
    expected = fnv1a(struct.pack("=Q", 3) + b"".join(struct.pack("=dd", t, h) for t, h in rows))
    assert checksum == expected


def test_the_checksum_follows_the_values_not_the_text(parser):
    same = parser(b"0,0\n1,1\n")[2]
    assert parser(b"time,y_ground\r\n0.0 , 0\r\n1e0,1.000\r\n")[2] == same
    assert parser(b"0,0\n1,2\n")[2] != same


def test_the_parser_takes_a_buffer_that_is_not_nul_terminated(parser):
    status, rows, _, _ = parser(b"0,0\n1,1")                # no line end at the end either
    assert status == 0 and rows == [(0.0, 0.0), (1.0, 1.0)]


# ---- Resource URIs ------------------------------------------------------------------------

@pytest.mark.parametrize("uri", ["file:///x/%2", "file:///x/%", "file:///x/% 41", "file:///x/%+4",
                                 "file:///x/%00y", "file:///x/%zz"])
def test_a_malformed_file_uri_refuses_instantiation_and_names_it(unzipped, uri):
    inst = unzipped.instance(resource_location=uri)
    try:
        assert inst.slave.component is None
        assert f"resource location '{uri}' is not a valid file URI" in inst.log_text()
    finally:
        inst.free()


@pytest.fixture
def spaced_resources(unzipped, tmp_path):
    """A copy of the FMU's resources in a directory whose name needs escaping."""
    directory = tmp_path / "res dir %"
    shutil.copytree(os.path.join(unzipped.directory, "resources"), directory)
    return str(directory).replace("%", "%25").replace(" ", "%20")


@pytest.mark.parametrize("form", ["file://{}", "file:{}", "file://localhost{}"])
def test_valid_file_uri_forms_find_the_resources(unzipped, spaced_resources, form):
    inst = unzipped.instance(resource_location=form.format(spaced_resources))
    try:
        assert inst.slave.component is not None
        assert inst.start(terrain_file="demo_terrain.csv") == OK, inst.log_text()
    finally:
        inst.free()


def test_a_non_file_uri_leaves_no_resource_directory(unzipped):
    inst = unzipped.instance(resource_location="http://example.org/resources")
    try:
        assert inst.slave.component is not None
        assert inst.start(terrain_file="demo_terrain.csv") == ERROR
        assert "instantiated without a resource location" in inst.log_text()
    finally:
        inst.free()
