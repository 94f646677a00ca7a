"""Mutation check: do the tests catch the faults they are there to catch?

Applies each mutant of tools/mutants.py (one exact text replacement) to a scratch copy
of the repository, rebuilds only what the mutant changed, runs only the tests that
cover it and prints a killed/survived table; the exit status is 1 if a mutant
survived or could not be checked, 2 for a bad option or mutant list.

The scratch copy is the repository's files as they are in the working tree (tracked
and untracked, not ignored: ``git ls-files``) in a private temporary folder (mode
0700), removed at the end; the working tree itself is never written. The tests run in
the copy with it first on PYTHONPATH, so a Python mutant needs no build. When a C
mutant is selected the copy's FMUs and native kernel are built once with CMake into
the copy's ``build/`` (about a minute; no win64 DLLs) and every test run uses them
(``TRACTION_FMU_DIR``, ``TRACTION_KERNEL``); a C mutant then rebuilds only the FMUs
that compile the mutated file (both FMI versions), or the kernel, and they are
rebuilt from the restored file afterwards. Without C mutants the installed
package's FMUs and kernel are used.

A mutant is *killed* when its tests fail (pytest exit status 1), *survived* when they
all pass, *error* when its snippet is not found exactly once, the build fails, or
pytest cannot run the tests named (a test id that no longer exists). A run that
exceeds the time limit counts as killed, with "timeout" as the killer. At the end the
tests that killed mutants are run once more on the unmutated copy: a test that fails
there too proves nothing, and its mutants become errors.

    .venv/bin/python tools/mutation_check.py             # every mutant
    .venv/bin/python tools/mutation_check.py --list
    .venv/bin/python tools/mutation_check.py --only powersupply-r1-doubled --only gauss-seidel-order-reversed
"""
from __future__ import annotations

import argparse
import importlib.util
import os
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_MUTANTS = REPO / "tools" / "mutants.py"
FMU_SOURCES = "fmus_src"
BUILD_PROJECT = "fmu_build"
KERNEL_SOURCES = ("orchestrator/native/kernel.c", "orchestrator/native/kernel.h")
#: No .pyc files: a mutant of the same size written within the same second as the
#: original would otherwise be imported from the original's stale bytecode, or the reverse.
NO_BYTECODE = {"PYTHONDONTWRITEBYTECODE": "1"}

KILLED, SURVIVED, ERROR = "killed", "survived", "error"


class MutantListError(Exception):
    """The mutant list itself is wrong (bad file, duplicate or unknown id)."""


@dataclass
class Outcome:
    mutant: object
    status: str
    detail: str = ""           # the killing test, or what went wrong
    seconds: float = 0.0
    killers: list[str] = field(default_factory=list)


# -- the mutant list --------------------------------------------------------------------

def load_mutants(path: Path) -> list:
    """MUTANTS of the module at ``path`` (tools/mutants.py by default)."""
    if not path.is_file():
        raise MutantListError(f"{path}: no such mutant list")
    spec = importlib.util.spec_from_file_location(f"mutant_list_{abs(hash(str(path)))}", path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module   # dataclasses look their module up
    spec.loader.exec_module(module)
    mutants = getattr(module, "MUTANTS", None)
    if not isinstance(mutants, list) or not mutants:
        raise MutantListError(f"{path}: defines no MUTANTS list")
    seen = set()
    for mutant in mutants:
        if mutant.id in seen:
            raise MutantListError(f"{path}: mutant id {mutant.id!r} appears twice")
        seen.add(mutant.id)
        if not mutant.tests:
            raise MutantListError(f"{path}: mutant {mutant.id!r} names no tests")
    return mutants


def select(mutants: list, only: list[str]) -> list:
    if not only:
        return mutants
    wanted = [i for item in only for i in item.split(",") if i]
    known = {m.id for m in mutants}
    unknown = [i for i in wanted if i not in known]
    if unknown:
        raise MutantListError(f"unknown mutant id(s): {', '.join(unknown)} (--list shows them)")
    return [m for m in mutants if m.id in wanted]


def is_c(mutant) -> bool:
    """Whether the mutant changes something CMake builds (an FMU, the kernel, the build itself)."""
    return mutant.file.startswith((FMU_SOURCES + "/", BUILD_PROJECT + "/")) or mutant.file in KERNEL_SOURCES


# -- the scratch copy -----------------------------------------------------------------------

def repository_files(repo: Path) -> list[str]:
    """The working tree's files, tracked and untracked, without the ignored ones
    (.venv, build trees, results)."""
    listed = subprocess.run(["git", "-C", str(repo), "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                            capture_output=True, check=True).stdout.decode()
    return [name for name in listed.split("\0") if name and (repo / name).is_file()]


def fmi_headers() -> str:
    import fmpy
    return os.path.join(os.path.dirname(fmpy.__file__), "c-code")


class Workspace:
    """One scratch copy of the repository, with its own build when C mutants run."""

    def __init__(self, root: Path, files: list[str], python: str):
        self.root = root
        self.python = python
        self.build = root / "build"
        self.built = False
        for name in files:
            target = root / name
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(REPO / name, target)

    def environment(self) -> dict[str, str]:
        env = dict(os.environ, **NO_BYTECODE)
        env["PYTHONPATH"] = os.pathsep.join([str(self.root)] + ([env["PYTHONPATH"]] if env.get("PYTHONPATH") else []))
        if self.built:
            env["TRACTION_FMU_DIR"] = str(self.build / "fmus")
            env["TRACTION_KERNEL"] = str(self.kernel_library())
        else:
            env.pop("TRACTION_FMU_DIR", None)
            env.pop("TRACTION_KERNEL", None)
        return env

    def kernel_library(self) -> Path:
        """The built kernel (traction_kernel.so, .dylib or .dll)."""
        found = sorted((self.build / "lib" / "kernel").glob("traction_kernel.*"))
        if not found:
            raise BuildError(f"no traction_kernel library in {self.build / 'lib' / 'kernel'}")
        return found[0]

    def build_all(self) -> None:
        """Configure and build every FMU and the kernel once (no win64 DLLs)."""
        self._run(["cmake", "-S", str(self.root / "fmu_build"), "-B", str(self.build), "-DFMU_WINDOWS_BINARIES=OFF",
                   f"-DFMI_HEADERS_DIR={fmi_headers()}", "-DCMAKE_BUILD_TYPE=Release"])
        self._run(["cmake", "--build", str(self.build), "-j2"])
        self.kernel_library()
        self.built = True

    def build_targets(self, targets: list[str]) -> None:
        self._run(["cmake", "--build", str(self.build), "--target", *targets])

    def _run(self, command: list[str]) -> None:
        done = subprocess.run(command, capture_output=True, text=True)
        if done.returncode != 0:
            lines = (done.stdout + done.stderr).strip().splitlines()
            errors = [line.strip() for line in lines if "error" in line.lower()][:2] or lines[-3:]
            raise BuildError(f"{' '.join(command[:2])} failed: " + " | ".join(errors))

    def targets_of(self, relative: str) -> list[str]:
        """CMake targets that compile this file: the kernel, or both FMI versions of
        every model whose sources include it (a model's own folder, a common header,
        the framework); everything for a change to the build project."""
        if relative in KERNEL_SOURCES:
            return ["traction_kernel"]
        if relative.startswith(BUILD_PROJECT + "/"):
            return ["all"]
        parts = Path(relative).parts
        models = [p.name for p in (self.root / FMU_SOURCES).iterdir()
                  if p.is_dir() and (p / "variables.h").is_file()]
        if parts[1] in models:
            chosen = [parts[1]]
        elif parts[1] == "common":
            header = re.compile(rf'#include\s+"{re.escape(parts[-1])}"')
            chosen = [m for m in models if any(header.search(f.read_text(errors="replace"))
                                               for f in (self.root / FMU_SOURCES / m).glob("*.[ch]"))]
            # a header included by another common header reaches the models through it
            chosen = chosen or models
        else:
            chosen = models
        return [f"{m}_fmi{v}_fmu" for m in sorted(chosen) for v in (2, 3)]


class BuildError(Exception):
    pass


# -- one mutant -----------------------------------------------------------------------------

def apply(workspace: Workspace, mutant) -> str:
    """Write the mutant into the copy; returns the original text of the file."""
    path = workspace.root / mutant.file
    if not path.is_file():
        raise ApplyError(f"{mutant.file} does not exist")
    text = path.read_text()
    found = text.count(mutant.original)
    if found != 1:
        raise ApplyError(f"the snippet occurs {found} times in {mutant.file} (must be exactly once): "
                         f"{mutant.original.strip()[:80]!r}")
    path.write_text(text.replace(mutant.original, mutant.replacement))
    return text


class ApplyError(Exception):
    pass


def pytest_command(python: str, tests, keyword: str | None) -> list[str]:
    command = [python, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", "-rfE", *tests]
    if keyword:
        command += ["-k", keyword]
    return command


def run_tests(workspace: Workspace, tests, keyword: str | None, timeout_s: float) -> tuple[int | None, str]:
    """pytest's exit status (None after the timeout) and its output, run in the copy."""
    process = subprocess.Popen(pytest_command(workspace.python, tests, keyword), cwd=workspace.root,
                               env=workspace.environment(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                               text=True, start_new_session=True)
    try:
        output, _ = process.communicate(timeout=timeout_s)
        return process.returncode, output
    except subprocess.TimeoutExpired:
        os.killpg(process.pid, signal.SIGKILL)
        output, _ = process.communicate()
        return None, output
    except BaseException:  # Ctrl-C: the tests run in their own session, stop them too
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
        raise


#: A line of pytest's short test summary (-rfE): "FAILED <node id> - <message>" (a
#: node id's parameters may hold spaces).
FAILED_LINE = re.compile(r"^(?:FAILED|ERROR) (\S.*?)(?: - .*)?$", re.MULTILINE)
SUMMARY_HEADER = re.compile(r"^=+ short test summary info =+$", re.MULTILINE)


def failed_tests(output: str) -> list[str]:
    """The node ids of the failed tests, from the short test summary only (captured
    log lines of a failure may start with ERROR too)."""
    header = SUMMARY_HEADER.search(output)
    return FAILED_LINE.findall(output[header.end():]) if header else []


def check_mutant(workspace: Workspace, mutant, timeout_s: float) -> Outcome:
    start = time.perf_counter()
    original_text = None
    targets = workspace.targets_of(mutant.file) if is_c(mutant) else []
    try:
        original_text = apply(workspace, mutant)
        if targets:
            workspace.build_targets(targets)
        status, output = run_tests(workspace, mutant.tests, mutant.keyword, timeout_s)
    except (ApplyError, BuildError) as e:
        return Outcome(mutant, ERROR, str(e), time.perf_counter() - start)
    finally:
        if original_text is not None:
            (workspace.root / mutant.file).write_text(original_text)
            if targets:
                try:
                    workspace.build_targets(targets)
                except BuildError as e:  # the unmutated source built before: say so loudly
                    raise RuntimeError(f"rebuilding {mutant.file} after mutant {mutant.id}: {e}") from e
    seconds = time.perf_counter() - start
    if status is None:
        return Outcome(mutant, KILLED, f"timeout after {timeout_s:g} s", seconds)
    if status == 0:
        return Outcome(mutant, SURVIVED, "", seconds)
    killers = failed_tests(output)
    if status == 1 and killers:
        return Outcome(mutant, KILLED, killers[0], seconds, killers)
    last = output.strip().splitlines()[-3:] if output.strip() else ["no output"]
    return Outcome(mutant, ERROR, f"pytest exit status {status}: " + " | ".join(last), seconds)


def baseline_check(workspace: Workspace, outcomes: list[Outcome], timeout_s: float) -> None:
    """The killing tests must pass on the unmutated copy; the mutants of one that does
    not become errors."""
    killers = sorted({o.killers[0] for o in outcomes if o.status == KILLED and o.killers})
    if not killers:
        return
    status, output = run_tests(workspace, killers, None, timeout_s * 2)
    if status == 0:
        return
    failing = set(failed_tests(output)) if status == 1 else set(killers)
    why = ("fails without the mutant too" if status == 1 else
           f"could not be run on the unmutated copy ({'timeout' if status is None else f'pytest exit status {status}'})")
    for outcome in outcomes:
        if outcome.status == KILLED and outcome.killers and outcome.killers[0] in failing:
            outcome.status = ERROR
            outcome.detail = f"{outcome.killers[0]} {why}"


# -- output -------------------------------------------------------------------------------

def print_list(mutants: list) -> None:
    for m in mutants:
        tests = " ".join(m.tests) + (f" -k {m.keyword!r}" if m.keyword else "")
        print(f"{m.id}\n    {m.what}\n    file:  {m.file}\n    tests: {tests}")


def print_table(outcomes: list[Outcome], wall_s: float) -> None:
    id_width = max(len("mutant"), *(len(o.mutant.id) for o in outcomes))
    print()
    print(f"{'mutant':<{id_width}}  {'result':<8}  {'time':>6}  killed by / what went wrong")
    print(f"{'-' * id_width}  {'-' * 8}  {'-' * 6}  {'-' * 40}")
    for o in outcomes:
        print(f"{o.mutant.id:<{id_width}}  {o.status:<8}  {o.seconds:5.0f}s  {o.detail}")
        print(f"{'':<{id_width}}  {'':<8}  {'':>6}  ({o.mutant.what})")
    counts = {s: sum(o.status == s for o in outcomes) for s in (KILLED, SURVIVED, ERROR)}
    print(f"\n{len(outcomes)} mutants: {counts[KILLED]} killed, {counts[SURVIVED]} survived, "
          f"{counts[ERROR]} errors; {wall_s:.0f} s")


# -- main ---------------------------------------------------------------------------------

def parse_arguments(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="mutation_check.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true", help="list the mutants and exit")
    parser.add_argument("--only", action="append", default=[], metavar="ID",
                        help="check only this mutant (repeat, or separate ids with commas)")
    parser.add_argument("--jobs", type=int, default=1, metavar="N",
                        help="mutants checked at the same time, each in its own copy (default 1)")
    parser.add_argument("--timeout", type=float, default=600.0, metavar="SECONDS",
                        help="time limit of one mutant's tests (default 600)")
    parser.add_argument("--mutants", type=Path, default=DEFAULT_MUTANTS, metavar="FILE",
                        help="the mutant list, a Python module defining MUTANTS (default tools/mutants.py)")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip running the killing tests on the unmutated copy at the end")
    args = parser.parse_args(argv)
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, not {args.jobs}")
    if args.timeout <= 0:
        parser.error(f"--timeout must be positive, not {args.timeout:g}")
    return args


def main(argv: list[str] | None = None) -> int:
    args = parse_arguments(argv)
    try:
        mutants = select(load_mutants(args.mutants.resolve()), args.only)
    except MutantListError as e:
        print(f"mutation_check: {e}", file=sys.stderr)
        return 2
    if args.list:
        print_list(mutants)
        return 0

    wall0 = time.perf_counter()
    files = repository_files(REPO)
    needs_build = any(is_c(m) for m in mutants)
    jobs = min(args.jobs, len(mutants))
    scratch = Path(tempfile.mkdtemp(prefix="mutation-check-"))   # mode 0700
    print_lock = threading.Lock()
    try:
        workspaces = []
        for j in range(jobs):
            workspace = Workspace(scratch / f"copy{j}", files, sys.executable)
            if needs_build:
                print(f"building the FMUs and the kernel in copy {j} ...", flush=True)
                try:
                    workspace.build_all()
                except BuildError as e:
                    print(f"mutation_check: the unmutated copy does not build: {e}", file=sys.stderr)
                    return 1
            workspaces.append(workspace)
        print(f"{len(mutants)} mutants, {jobs} at a time; FMUs and kernel "
              + ("built from the copy" if needs_build else "of the installed package"), flush=True)

        free = list(workspaces)
        free_lock = threading.Lock()

        def check(mutant) -> Outcome:
            with free_lock:
                workspace = free.pop()
            try:
                outcome = check_mutant(workspace, mutant, args.timeout)
            finally:
                with free_lock:
                    free.append(workspace)
            with print_lock:
                print(f"  {outcome.status:<8} {mutant.id} ({outcome.seconds:.0f} s) {outcome.detail}", flush=True)
            return outcome

        with ThreadPoolExecutor(max_workers=jobs) as pool:
            outcomes = list(pool.map(check, mutants))
        if not args.no_baseline:
            baseline_check(workspaces[0], outcomes, args.timeout)
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    print_table(outcomes, time.perf_counter() - wall0)
    return 0 if all(o.status == KILLED for o in outcomes) else 1


if __name__ == "__main__":
    sys.exit(main())
