"""Build and run the fuzz targets tests/fuzz/fuzz_<name>.c under ASan and UBSan.

    python tests/fuzz/run_fuzz.py [--seconds S] [--runs N] [--seed K] [target ...]

Each target is linked with all of build_fmu.C_SOURCES and the FMI 3.0 layer: with clang and libFuzzer
(-fsanitize=fuzzer,address,undefined) when clang is installed, otherwise with gcc and
mutation_driver.c. Every file in corpus/<name>/ and crashes/<name>/ is replayed first,
then the target is fuzzed for S seconds (or N mutated inputs) with leak detection on. A new
crash is saved into crashes/<name>/ (--crash-dir elsewhere): commit it as a regression input.
Prints per target: executions, crashes, leaks, seconds; exits 1 on any crash, leak or
sanitizer report.
"""
from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from orchestrator.sim.fmu_build import builder

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent.parent
build_fmu = builder()       # the build script the installed package uses

DRIVER = HERE / "mutation_driver.c"
SANITIZER_MARKERS = ("ERROR: AddressSanitizer", "ERROR: LeakSanitizer", "runtime error:",
                     "UndefinedBehaviorSanitizer", "ERROR: libFuzzer", "deadly signal")
SANITIZER_ENVIRONMENT = {
    # handle_abort: an abort (a target's invariant check, or UBSan below) goes through
    # ASan's death callback, which saves the input. gcc's UBSan runtime would otherwise
    # exit without calling it.
    "ASAN_OPTIONS": "detect_leaks=1:handle_abort=1:abort_on_error=0:symbolize=1",
    "UBSAN_OPTIONS": "print_stacktrace=1:halt_on_error=1:abort_on_error=1",
}
MAX_LEN = 4096
HANG_MARGIN = 300  # seconds beyond the fuzzing budget before a run counts as hung


@dataclass
class Result:
    target: str
    executions: int
    crashes: int
    leaks: int
    seconds: float
    returncode: int
    output: str

    @property
    def sanitizer_report(self) -> bool:
        return any(marker in self.output for marker in SANITIZER_MARKERS)

    @property
    def ok(self) -> bool:
        return self.returncode == 0 and not self.crashes and not self.leaks and not self.sanitizer_report

    def line(self) -> str:
        return (f"{self.target}: executions {self.executions} crashes {self.crashes} "
                f"leaks {self.leaks} seconds {self.seconds:.1f}")


def targets() -> list[str]:
    """Target names, from tests/fuzz/fuzz_<name>.c."""
    return sorted(path.stem.removeprefix("fuzz_") for path in HERE.glob("fuzz_*.c"))


def corpus_dir(target: str) -> Path:
    return HERE / "corpus" / target


def crashes_dir(target: str) -> Path:
    return HERE / "crashes" / target


def uses_libfuzzer() -> bool:
    return shutil.which("clang") is not None


def build(target: str, directory: Path) -> Path:
    """The target's executable in directory, with sanitizers; raise BuildError on failure."""
    directory.mkdir(parents=True, exist_ok=True)
    build_fmu.write_guid_header(directory, build_fmu.source_guid())
    # Both FMI layers over the one core: their function names do not clash.
    linked = [*build_fmu.C_SOURCES, build_fmu.LAYER_SOURCES[3]]
    sources = [build_fmu.SOURCE_DIR / s for s in linked] + [HERE / f"fuzz_{target}.c"]
    common = ["-g", "-O1", "-fno-omit-frame-pointer", "-fno-sanitize-recover=all"]
    if uses_libfuzzer():
        compiler, flags = "clang", ["-fsanitize=fuzzer,address,undefined", *common]
    else:
        compiler, flags = "gcc", ["-fsanitize=address,undefined", *common]
        sources.append(DRIVER)
    return build_fmu.compile_c(sources, directory / f"fuzz_{target}",
                               [build_fmu.SOURCE_DIR, directory, build_fmu.fmi_headers()],
                               shared=False, compiler=compiler, extra_flags=flags)


def _inputs(target: str) -> list[Path]:
    return [d for d in (corpus_dir(target), crashes_dir(target)) if d.is_dir()]


def _driver_command(executable: Path, inputs: list[Path], seconds: float, runs: int, seed: int,
                    crash_dir: Path) -> list[str]:
    return [str(executable), "--seconds", str(seconds), "--runs", str(runs), "--seed", str(seed),
            "--max-len", str(MAX_LEN), "--crash-dir", str(crash_dir), *map(str, inputs)]


def _libfuzzer_command(executable: Path, inputs: list[Path], seconds: float, runs: int, seed: int,
                       crash_dir: Path, scratch: Path) -> list[str]:
    common = [str(executable), f"-seed={seed}", f"-max_len={MAX_LEN}", "-detect_leaks=1",
              "-print_final_stats=1", f"-artifact_prefix={crash_dir}/"]
    if not runs and not seconds:  # replay only: libFuzzer runs each file it is given once
        return common + [str(f) for d in inputs for f in sorted(d.iterdir())
                         if f.is_file() and not f.name.startswith(".")]
    budget = f"-runs={runs}" if runs else f"-max_total_time={max(1, round(seconds))}"
    # New inputs go to the first corpus directory: a scratch one, not the committed corpus.
    return common + [budget, str(scratch), *map(str, inputs)]


def _count(pattern: str, text: str) -> int | None:
    match = re.search(pattern, text, re.MULTILINE)
    return int(match.group(1)) if match else None


def run(target: str, executable: Path, *, seconds: float = 0.0, runs: int = 0, seed: int = 1,
        crash_dir: Path | None = None) -> Result:
    """Replay the target's corpus and crashes, then fuzz it for seconds or runs (0, 0: replay only)."""
    crash_dir = crash_dir or crashes_dir(target)
    crash_dir.mkdir(parents=True, exist_ok=True)
    environment = {**os.environ, **SANITIZER_ENVIRONMENT}
    started = time.monotonic()
    with tempfile.TemporaryDirectory() as scratch:
        if uses_libfuzzer():
            command = _libfuzzer_command(executable, _inputs(target), seconds, runs, seed, crash_dir,
                                         Path(scratch))
        else:
            command = _driver_command(executable, _inputs(target), seconds, runs, seed, crash_dir)
        try:
            completed = subprocess.run(command, capture_output=True, text=True, env=environment,
                                       errors="replace", timeout=seconds + HANG_MARGIN)
            output, returncode = completed.stdout + completed.stderr, completed.returncode
        except subprocess.TimeoutExpired as expired:
            output = f"{target}: no result after {seconds + HANG_MARGIN:.0f} s: a hang\n{expired.stderr or ''}"
            returncode = -1
    elapsed = time.monotonic() - started
    executions = (_count(r"^executions (\d+)", output)
                  or _count(r"stat::number_of_executed_units: (\d+)", output)
                  or len(re.findall(r"^Executed .* in \d+ ms", output, re.MULTILINE)))
    leaks = 1 if "LeakSanitizer" in output or (_count(r" leaks (\d+)", output) or 0) else 0
    crashes = 1 if returncode != 0 and not leaks else 0
    return Result(target, executions, crashes, leaks, elapsed, returncode, output)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("targets", nargs="*", help=f"targets to run (default: all of {', '.join(targets())})")
    parser.add_argument("--seconds", type=float, default=60.0, help="fuzzing time per target (default %(default)s)")
    parser.add_argument("--runs", type=int, default=0, help="mutated inputs per target instead of a time budget")
    parser.add_argument("--seed", type=int, default=1, help="PRNG seed (default %(default)s)")
    parser.add_argument("--build-dir", type=Path, default=ROOT / "build" / "fuzz")
    parser.add_argument("--crash-dir", type=Path, help="where new crashes go (default tests/fuzz/crashes/<target>)")
    args = parser.parse_args(argv)
    unknown = set(args.targets) - set(targets())
    if unknown:
        parser.error(f"unknown target(s) {', '.join(sorted(unknown))}; there are {', '.join(targets())}")
    seconds = 0.0 if args.runs else args.seconds
    failed = False
    for target in args.targets or targets():
        try:
            executable = build(target, args.build_dir)
        except build_fmu.BuildError as error:
            print(f"{target}: build failed: {error}", file=sys.stderr)
            failed = True
            continue
        crash_dir = args.crash_dir / target if args.crash_dir else None
        result = run(target, executable, seconds=seconds, runs=args.runs, seed=args.seed, crash_dir=crash_dir)
        if not result.ok:
            print(result.output[-6000:], file=sys.stderr)
            failed = True
        print(result.line(), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
