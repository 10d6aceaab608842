"""Continue a published Table 1 cell under a changed setting, beside it: a diagnosis, never a table cell.

A question such as "would the chair_mo controller learn the stand-up if its episodes covered the whole clip?" is
answered fastest from the cell's own controller, not from a fresh run. This restores the published cell (a record
published ``--trainable``) into ``ROOT``, copies its run folder to ``<cell folder>.<NAME>``, applies ``--set``
to that copy's configuration and trains the copy for ``--minutes`` with the cell's own command (its ``--out`` the
copy, the overrides appended to its ``--set``). The copy records where it came from in ``branch.json``; the
published cell is not touched. Rerunning the same command continues the branch.

    python scripts/branch_cell.py --motions CLIPS --method summon_physics --motion chair_mo --name ep600 \\
        --minutes 8 --set env.episode_length=600
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import shutil
import subprocess
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from inferact.errors import InferactError  # noqa: E402


def branch_config(config: dict, overrides: list[str]) -> dict:
    """``config`` (a run's ``config.json``) with ``overrides`` applied, in the form its trainer writes (the trainer's
    command, given the same overrides, validates them before anything compiles and compares the result with this)."""
    from inferact.runs.overrides import apply_overrides
    from inferact.runs.run_kind import run_kind, with_kind

    kind = run_kind(config)
    if kind == "layout":
        from inferact.layout.dual import config_from_dict, config_to_dict
    elif kind == "track":
        from inferact.track.tracker import config_from_dict, config_to_dict
    else:
        raise InferactError(f"a {kind} configuration has no controller to continue; branch a physics cell")
    return with_kind(config_to_dict(apply_overrides(config_from_dict(config), overrides)), kind)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--suite", default="table1", choices=("table1", "ablation"))
    p.add_argument("--preset", default="cpu")
    p.add_argument("--motions", required=True, help="the clip folder the cell was run on (as the suite's --motions)")
    p.add_argument("--method", required=True, help="the cell's method, e.g. inferact, summon_physics, plain_rl")
    p.add_argument("--motion", required=True, help="the cell's motion name, e.g. chair_mo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--publish", default=str(REPO / "results" / "table1_cpu"), help="where the cell is published")
    p.add_argument("--root", default=str(REPO / "runs" / "branch"), help="suite root the cell is restored into")
    p.add_argument("--name", required=True, help="the branch's name: its folder is <cell folder>.<NAME>")
    p.add_argument("--minutes", type=float, required=True, help="training minutes in this call (rerun to continue)")
    p.add_argument("--set", nargs="+", required=True, metavar="KEY=VALUE", help="the changed settings")
    args = p.parse_args(argv)
    if not args.name.replace("_", "").replace("-", "").isalnum():
        raise SystemExit(f"--name {args.name!r}: use letters, digits, - and _ only")
    return args


def prepare_branch(args: argparse.Namespace) -> tuple[Path, list[str]]:
    """The branch folder (made on the first call: the cell restored, copied, its config changed) and the command
    that trains it."""
    from inferact.harness.publish import RECORD, matching_record, restore_cell, run_config_path
    from inferact.harness.suites import expand_suite, folder_motions

    root, published = Path(args.root).resolve(), Path(args.publish).resolve()
    cells = expand_suite(args.suite, args.preset, root=root, motions=folder_motions(args.motions))
    by_name = {(c.method.name, c.motion.name, c.seed): c for c in cells}
    cell = by_name.get((args.method, args.motion, args.seed))
    if cell is None:
        raise SystemExit(f"no cell {args.method}/{args.motion}/s{args.seed} in suite {args.suite} on {args.motions}")
    branch = cell.run_dir.with_name(f"{cell.run_dir.name}.{args.name}")
    if (branch / "branch.json").is_file():
        told = json.loads((branch / "branch.json").read_text())["set"]
        if told != args.set:
            raise SystemExit(f"{branch} was branched with --set {' '.join(told)}; pass the same, or another --name")
    else:
        source = matching_record(cell, root, published)
        if source is None:
            raise SystemExit(f"{cell.name}: no published record of today's configuration in {published}")
        record = json.loads((source / RECORD).read_text())
        if record.get("trainable") is not True:
            raise SystemExit(f"{cell.name}: published with an evaluation-only checkpoint; it cannot be continued")
        config = run_config_path(cell)  # SUMMON in physics: its controller's, in tracker/
        if cell.method.kind == "summon_physics":  # its command reads the kinematic SUMMON cell's layout
            restore_cell(by_name[("summon", args.motion, 0)], root, published)
        restore_cell(cell, root, published, to_continue=True)
        changed = branch_config(json.loads(config.read_text()), args.set)  # a bad --set fails before the copy
        shutil.rmtree(branch, ignore_errors=True)
        shutil.copytree(cell.run_dir, branch)
        run_config_path(cell, branch).write_text(json.dumps(changed, indent=2) + "\n")
        (branch / "branch.json").write_text(json.dumps(
            {"from": cell.name, "record": str(source.relative_to(REPO)) if source.is_relative_to(REPO) else str(source),
             "from_env_steps": record.get("env_steps"), "from_commits": record.get("commits"), "set": args.set,
             "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds")}, indent=2) + "\n")
        print(f"{cell.name} at {record.get('env_steps', 0) / 1e6:.2f}M env steps branched into {branch} with {' '.join(args.set)}")
    command = list(cell.command)
    command[command.index("--out") + 1] = str(branch)
    command += [*args.set, "--minutes", str(args.minutes)]  # the cell's command ends with its --set items
    return branch, command


def main(argv: list[str] | None = None) -> int:
    _, command = prepare_branch(parse_args(argv))
    print("$ " + " ".join(command), flush=True)
    return subprocess.call(command, cwd=REPO)


if __name__ == "__main__":
    try:
        sys.exit(main())
    except InferactError as e:
        sys.exit(f"error: {e}")
