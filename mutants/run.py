"""``make mutants``: mutation testing of celtex's core modules, a measurement like ``make bench``.

    .venv/bin/python mutants/run.py [MODULE ...] [--count] [--resume]

For each module of ``mutants/targets.toml`` (all but the optional ones, in order, or those
named), one at a time: copy the package (``celtex.graph`` = graph/, ``celtex.nodes`` = nodes/,
``celtex.schemas`` = schemas/, as pyproject's package-dir maps them) into
``mutants/work/<module>/celtex/`` and put it first on PYTHONPATH, so the tests import the copy
instead of the editable install; make every cosmic-ray mutant of that module's file
(``cosmic-ray init``); skip those outside the functions listed, those of the excluded
operators and those in annotations (:func:`not_code`); run the module's tests unmutated once (they must pass; their time sets the
timeout); then run them on every mutant (``cosmic-ray exec``, serially: one core).

cosmic-ray rather than mutmut 3: mutmut 3 imports the mutated copy by the file's path
(``graph.keys``) and switches mutants on by the function's ``__module__``
(``celtex.graph.keys``), which this package-dir layout never matches, so no mutant would run;
cosmic-ray edits the file itself and runs any test command.

Reports, per module, mutants made, killed, survived, and the kill rate (killed / mutants, and
killed / (mutants - equivalent)), with every survivor's id, function, line and diff, to
``mutants/results/<module>.txt`` and a table of every module measured so far to
``mutants/results/summary.md`` (both ignored by git). A survivor that cannot be killed, a
mutant that changes nothing observable, is listed by its id with a one-line reason in
``mutants/EQUIVALENT.md``.

``--count`` only makes and filters the mutants and says how many there are; ``--resume``
goes on with a session interrupted earlier (cosmic-ray keeps each result as it comes);
``--retest`` runs the tests again on the survivors of the last session only (after new
tests were written; the module itself must not have changed since).
"""

from __future__ import annotations

import argparse
import ast
import hashlib
import json
import os
import re
import shlex
import shutil
import sqlite3
import subprocess
import sys
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
WORK, RESULTS = HERE / "work", HERE / "results"
EQUIVALENT = HERE / "EQUIVALENT.md"
PACKAGES = {"graph": "graph", "nodes": "nodes", "schemas": "schemas"}  # celtex.<name> = <folder>
COSMIC_RAY = Path(sys.executable).with_name("cosmic-ray")
TESTDATA = ROOT.parent / "shared" / "testdata"


@dataclass(frozen=True)
class Target:
    name: str
    path: str
    what: str
    functions: tuple[str, ...]
    tests: tuple[str, ...]
    optional: bool = False


def load_targets() -> tuple[dict, dict[str, Target]]:
    config = tomllib.loads((HERE / "targets.toml").read_text())
    targets = {name: Target(name, t["path"], t["what"], tuple(t["functions"]), tuple(t["tests"]), t.get("optional", False))
               for name, t in config["modules"].items()}
    return config["defaults"], targets


def function_ranges(source: str, names: tuple[str, ...]) -> dict[str, tuple[int, int]]:
    """Line ranges (decorators included) of the named top-level functions and methods
    (``Class.method``); nested functions belong to the function that holds them."""
    found: dict[str, tuple[int, int]] = {}

    def visit(body, prefix: str) -> None:
        for node in body:
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
                qualified = prefix + node.name
                if qualified in names:
                    found[qualified] = (min([node.lineno] + [d.lineno for d in node.decorator_list]), node.end_lineno)
                if isinstance(node, ast.ClassDef):
                    visit(node.body, qualified + ".")

    visit(ast.parse(source).body, "")
    missing = sorted(set(names) - set(found))
    if missing:
        raise SystemExit(f"mutants: targets.toml names functions that are not there: {', '.join(missing)}")
    return found


def signature_lines(source: str) -> set[int]:
    """The lines of every def's signature (from ``def`` to the line before its body)."""
    lines: set[int] = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)) and node.body[0].lineno > node.lineno:
            lines.update(range(node.lineno, node.body[0].lineno))
    return lines


def not_code(mutation, signatures: set[int]) -> bool:
    """A binary-operator mutant in a signature changes an annotation (``X | None``: never
    evaluated, the modules say ``from __future__ import annotations``) or the ``*`` marking
    keyword-only parameters (which every caller names anyway): not code that runs."""
    return mutation.operator_name.startswith("core/ReplaceBinaryOperator_") and mutation.start_pos[0] in signatures


def owner(line: int, ranges: dict[str, tuple[int, int]]) -> str | None:
    holders = [(end - start, name) for name, (start, end) in ranges.items() if start <= line <= end]
    return min(holders)[1] if holders else None


def prepare_copy(target: Target) -> Path:
    """A fresh copy of the package for this module's mutants; the folder to put on PYTHONPATH."""
    base = WORK / target.name
    shutil.rmtree(base, ignore_errors=True)
    for package, folder in PACKAGES.items():
        shutil.copytree(ROOT / folder, base / "celtex" / package, ignore=shutil.ignore_patterns("__pycache__"))
    return base


def module_in_copy(base: Path, target: Target) -> Path:
    folder, _, rest = target.path.partition("/")
    package = next(p for p, f in PACKAGES.items() if f == folder)
    return base / "celtex" / package / rest


def environment(base: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(base), env.get("PYTHONPATH")]))
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    if TESTDATA.is_dir():
        env.setdefault("CELTEX_TESTDATA", str(TESTDATA))
    return env


def test_command(target: Target) -> list[str]:
    return [sys.executable, "-m", "pytest", "-x", "-q", "-p", "no:cacheprovider", *target.tests]


def write_config(target: Target, module: Path, timeout: float) -> Path:
    config = WORK / f"{target.name}.toml"
    command = shlex.join(test_command(target))
    config.write_text(f'[cosmic-ray]\nmodule-path = "{module}"\ntimeout = {timeout:.0f}\nexcluded-modules = []\n'
                      f'test-command = "{command}"\n\n[cosmic-ray.distributor]\nname = "local"\n')
    return config


def filter_session(session: Path, ranges, signatures: set[int], exclude: list[str]) -> tuple[int, int]:
    """Skip the mutants outside the functions measured, of an excluded operator, or in a
    signature (:func:`not_code`); (kept, skipped)."""
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import WorkerOutcome, WorkResult

    excluded = re.compile("|".join(f"(?:{e})" for e in exclude)) if exclude else None
    with use_db(str(session), WorkDB.Mode.open) as db:
        items = list(db.pending_work_items)
        skip = [item.job_id for item in items
                if owner(item.mutations[0].start_pos[0], ranges) is None
                or (excluded and excluded.match(item.mutations[0].operator_name))
                or not_code(item.mutations[0], signatures)]
        if skip:
            db.set_multiple_results(skip, WorkResult(worker_outcome=WorkerOutcome.SKIPPED,
                                                     output="outside the functions measured, or an excluded operator"))
    return len(items) - len(skip), len(skip)


def equivalents() -> dict[str, str]:
    """Survivor ids judged equivalent, and why (mutants/EQUIVALENT.md: "- `id`: reason")."""
    if not EQUIVALENT.exists():
        return {}
    return {m.group(1): m.group(2).strip() for m in re.finditer(r"^- `([^`]+)`:?\s*(.*)$", EQUIVALENT.read_text(), re.M)}


def changed_lines(diff: str) -> tuple[str, str]:
    body = [line for line in (diff or "").splitlines() if not line.startswith(("---", "+++", "@@"))]
    return (" ".join(l[1:].strip() for l in body if l.startswith("-")),
            " ".join(l[1:].strip() for l in body if l.startswith("+")))


def report(target: Target, session: Path, ranges, signatures: set[int], seconds: float, baseline: float) -> dict:
    from cosmic_ray.work_db import WorkDB, use_db
    from cosmic_ray.work_item import TestOutcome, WorkerOutcome

    known = equivalents()
    counts = {"mutants": 0, "killed": 0, "survived": 0, "equivalent": 0, "other": 0}
    survivors, seen = [], {}
    with use_db(str(session), WorkDB.Mode.open) as db:
        done = list(db.completed_work_items)
        pending = db.num_work_items - len(done)
    for item, result in sorted(done, key=lambda r: (r[0].mutations[0].start_pos, r[0].mutations[0].operator_name)):
        mutation = item.mutations[0]
        if result.worker_outcome == WorkerOutcome.SKIPPED or not_code(mutation, signatures):
            continue  # (a session run before that filter may hold results for the latter)
        counts["mutants"] += 1
        if result.test_outcome == TestOutcome.KILLED:
            counts["killed"] += 1
            continue
        if result.test_outcome != TestOutcome.SURVIVED:
            counts["other"] += 1  # incompetent, or the worker itself failed: neither killed nor survived
            continue
        before, after = changed_lines(result.diff)
        function = owner(mutation.start_pos[0], ranges)
        operator = mutation.operator_name.removeprefix("core/")
        stem = (function, operator, before, after)
        seen[stem] = seen.get(stem, -1) + 1
        digest = hashlib.sha1("\0".join(map(str, (*stem, seen[stem]))).encode()).hexdigest()[:8]
        ident = f"{target.name}:{function}:{operator}:{digest}"
        why = known.get(ident)
        counts["survived"] += 1
        counts["equivalent"] += why is not None
        survivors.append({"id": ident, "function": function, "line": mutation.start_pos[0], "operator": operator,
                          "before": before, "after": after, "equivalent": why})
    n, killed = counts["mutants"], counts["killed"]
    summary = {"module": target.name, "path": target.path, "what": target.what, "functions": list(target.functions),
               "tests": list(target.tests), **counts, "pending": pending,
               "kill_rate": killed / n if n else None,
               "kill_rate_less_equivalent": killed / (n - counts["equivalent"]) if n > counts["equivalent"] else None,
               "seconds": round(seconds), "baseline_seconds": round(baseline, 1), "survivors": survivors}
    RESULTS.mkdir(exist_ok=True)
    (RESULTS / f"{target.name}.json").write_text(json.dumps(summary, indent=1))
    lines = [f"{target.name}: {target.path} — {target.what}",
             f"functions: {', '.join(target.functions)}", f"tests: {shlex.join(target.tests)}",
             f"{n} mutants, {killed} killed, {counts['survived']} survived ({counts['equivalent']} equivalent), "
             f"{counts['other']} neither, {pending} not run; kill rate {rate(summary['kill_rate'])}, "
             f"less the equivalent {rate(summary['kill_rate_less_equivalent'])}; {seconds / 60:.0f} min "
             f"(tests unmutated {baseline:.1f} s)", ""]
    for s in survivors:
        lines += [f"{s['id']}  ({s['function']}, line {s['line']})" + (f"  EQUIVALENT: {s['equivalent']}" if s["equivalent"] else ""),
                  f"    - {s['before']}", f"    + {s['after']}"]
    (RESULTS / f"{target.name}.txt").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return summary


def rate(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.1f} %"


def write_summary(targets: dict[str, Target]) -> None:
    rows = ["| module | functions measured | mutants | killed | survived (equivalent) | kill rate | less equivalent |",
            "|---|---|---|---|---|---|---|"]
    for name in targets:
        path = RESULTS / f"{name}.json"
        if not path.exists():
            rows.append(f"| {name} | not measured | | | | | |")
            continue
        s = json.loads(path.read_text())
        rows.append(f"| {name} (`{s['path']}`) | {len(s['functions'])} | {s['mutants']} | {s['killed']} | "
                    f"{s['survived']} ({s['equivalent']}) | {rate(s['kill_rate'])} | {rate(s['kill_rate_less_equivalent'])} |")
    (RESULTS / "summary.md").write_text("# make mutants\n\n" + "\n".join(rows) + "\n\nSurvivors: mutants/results/<module>.txt\n")
    print("\n".join(rows))


def forget_survivors(target: Target, session: Path) -> int:
    """Make the last session's survivors pending again; how many."""
    module = module_in_copy(WORK / target.name, target)
    if not session.exists() or module.read_text() != (ROOT / target.path).read_text():
        raise SystemExit(f"mutants: {target.name}: no session, or {target.path} changed since: run it in full")
    with sqlite3.connect(session) as db:
        return db.execute("DELETE FROM work_results WHERE test_outcome = 'SURVIVED'").rowcount


def run(target: Target, defaults: dict, *, count_only: bool, resume: bool, retest: bool = False) -> None:
    session = WORK / f"{target.name}.sqlite"
    base = WORK / target.name
    if retest:
        print(f"mutants: {target.name}: retesting {forget_survivors(target, session)} survivors", flush=True)
    if not ((resume or retest) and session.exists() and base.exists()):
        WORK.mkdir(exist_ok=True)
        base = prepare_copy(target)
        module = module_in_copy(base, target)
        ranges = function_ranges(module.read_text(), target.functions)
        config = write_config(target, module, defaults["min-timeout"])
        session.unlink(missing_ok=True)
        subprocess.run([str(COSMIC_RAY), "init", str(config), str(session)], check=True, cwd=ROOT)
        kept, skipped = filter_session(session, ranges, signature_lines(module.read_text()),
                                       defaults.get("exclude-operators", []))
        print(f"mutants: {target.name}: {kept} mutants in {len(ranges)} functions ({skipped} others skipped)", flush=True)
    else:
        module = module_in_copy(base, target)
        ranges = function_ranges(module.read_text(), target.functions)
    if count_only:
        return
    env = environment(base)
    start = time.monotonic()
    baseline = subprocess.run(test_command(target), cwd=ROOT, env=env, capture_output=True, text=True)
    baseline_s = time.monotonic() - start
    if baseline.returncode != 0:
        raise SystemExit(f"mutants: {target.name}: the tests fail unmutated:\n{baseline.stdout[-3000:]}")
    timeout = max(defaults["min-timeout"], defaults["timeout-factor"] * baseline_s)
    config = write_config(target, module, timeout)
    print(f"mutants: {target.name}: tests pass unmutated in {baseline_s:.1f} s; each mutant gets {timeout:.0f} s", flush=True)
    start = time.monotonic()
    subprocess.run([str(COSMIC_RAY), "exec", str(config), str(session)], check=True, cwd=ROOT, env=env)
    if module.read_text() != (ROOT / target.path).read_text():
        raise SystemExit(f"mutants: {module} was left mutated")
    report(target, session, ranges, signature_lines(module.read_text()), time.monotonic() - start, baseline_s)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="*", help="modules of targets.toml (default: all but the optional, one at a time)")
    parser.add_argument("--count", action="store_true", help="only make and filter the mutants, and count them")
    parser.add_argument("--resume", action="store_true", help="go on with an interrupted session")
    parser.add_argument("--retest", action="store_true", help="run the tests again on the last session's survivors")
    parser.add_argument("--report", action="store_true", help="only report the sessions there are")
    args = parser.parse_args()
    defaults, targets = load_targets()
    unknown = sorted(set(args.modules) - set(targets))
    if unknown:
        raise SystemExit(f"mutants: no module {', '.join(unknown)} in targets.toml (there are {', '.join(targets)})")
    if not COSMIC_RAY.exists():
        raise SystemExit("mutants: cosmic-ray is not installed: pip install -e '.[mutants]'")
    for name in args.modules or [n for n, t in targets.items() if not t.optional]:
        target = targets[name]
        if args.report:
            module = module_in_copy(WORK / name, target)
            source = module.read_text()
            report(target, WORK / f"{name}.sqlite", function_ranges(source, target.functions), signature_lines(source),
                   0.0, 0.0)
        else:
            run(target, defaults, count_only=args.count, resume=args.resume, retest=args.retest)
    if not args.count:
        write_summary(targets)


if __name__ == "__main__":
    main()
