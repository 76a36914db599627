"""The regret table of a terrain mix (docs/terrain.md): what tuning for one terrain costs on the
mix, and what tuning for the mix costs on each terrain.

    python bench/regret.py [--config configs/trail-mix.toml] [--budget 640] [--out results/regret]

1. The study of --config's mix and one study per terrain of the mix, the terrain alone with
   every other setting equal (limits, seeds, start), each searched by the tuned GPS (the
   project's best optimizer on the realistic problem; --optimizers to change).
2. Each weighting's best of every study rescored with `compare --rescore --config F` on the
   mix's problem and on each single terrain's (their own seeds, as a study of F scores).
3. A markdown table per weighting: each best's score on the mix, its regret against the mix
   study's best (%; negative where the mix study's search fell short of another's best), and
   its score on each terrain alone.
"""
from __future__ import annotations

import argparse
import copy
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from orchestrator.study import config  # noqa: E402


def orchestrator(*args) -> None:
    subprocess.run([sys.executable, "-m", "orchestrator", *map(str, args)], check=True, cwd=ROOT)


def study_configs(path: str, budget: int, optimizers: list[str], out: Path) -> dict[str, Path]:
    """The mix's config and one per terrain of it ('mix' first), written under out/configs."""
    overrides = {"study.budget": budget, "study.optimizers": optimizers}
    mix = config.load(path, overrides)
    mix = config.resolve({**mix, "optimizers": {config.PRESET_KEY: "tuned"}})
    terrains = mix["evaluation"]["terrains"]
    if not terrains:
        raise SystemExit(f"{path} has no [evaluation] terrains: give a config with a terrain mix")
    folder = out / "configs"
    folder.mkdir(parents=True, exist_ok=True)
    paths = {"mix": config.save(mix, folder / "mix.toml")}
    for entry in terrains:
        alone = copy.deepcopy(mix)
        alone["study"]["name"] = f"{mix['study']['name']}-{entry['name']}-only"
        alone["evaluation"]["terrains"] = [{**entry, "weight": 1.0}]
        alone["terrain"] = {k: entry[k] for k in config.TERRAIN_KEYS}
        paths[entry["name"]] = config.save(config.resolve(alone), folder / f"{entry['name']}.toml")
    return paths


def run_studies(configs: dict[str, Path], out: Path) -> dict[str, Path]:
    folders = {}
    for name, path in configs.items():
        study = config.load(path)["study"]["name"]
        folders[name] = out / "studies" / study
        if not (folders[name] / "runs.csv").is_file():
            orchestrator("run", "--config", path, "--out", out / "studies", "--no-progress")
    return folders


def rescored(folders: dict[str, Path], configs: dict[str, Path], out: Path) -> dict[str, pd.DataFrame]:
    """Every study's bests scored on each problem: problem name -> comparison.csv."""
    tables = {}
    for problem, path in configs.items():
        where = out / "rescored" / problem
        orchestrator("compare", *folders.values(), "--rescore", "--config", path, "--out", where)
        tables[problem] = pd.read_csv(where / "comparison.csv")
    return tables


def regret_table(tables: dict[str, pd.DataFrame], configs: dict[str, Path]) -> str:
    """One markdown table per weighting: rows are the studies' bests, columns the problems."""
    problems = list(tables)
    tuned_for = {config.load(path)["study"]["name"]: name for name, path in configs.items()}
    lines = []
    for (w_gf, w_rc), rows in tables["mix"].groupby(["w_gf", "w_rc"], sort=False):
        mix_best = rows[rows["source"].map(tuned_for) == "mix"]["rescored_score"].iloc[0]
        lines += [f"\n**[{w_gf:g}, {w_rc:g}]**\n",
                  "| tuned for | on the mix | regret | " + " | ".join(f"on {p}" for p in problems[1:]) + " |",
                  "|---" * (len(problems) + 2) + "|"]
        for _, row in rows.iterrows():
            regret = 100 * (row["rescored_score"] - mix_best) / abs(mix_best) if mix_best else 0.0
            alone = [_score_of(tables[p], row) for p in problems[1:]]
            lines.append(f"| {tuned_for[row['source']]} | {row['rescored_score']:.5g} | {regret:+.2f} % | "
                         + " | ".join(f"{v:.5g}" for v in alone) + " |")
    return "\n".join(lines)


def _score_of(table: pd.DataFrame, row) -> float:
    """The score of row's tuning (same study, same weighting) in another problem's table."""
    same = table[(table["source"] == row["source"]) & (table["w_gf"] == row["w_gf"]) & (table["w_rc"] == row["w_rc"])]
    return float(same["rescored_score"].iloc[0])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--config", default="configs/trail-mix.toml")
    parser.add_argument("--budget", type=int, default=640)
    parser.add_argument("--optimizers", default="gps", help="comma-separated (default: gps)")
    parser.add_argument("--out", type=Path, default=Path("results/regret"))
    args = parser.parse_args(argv)
    configs = study_configs(args.config, args.budget, args.optimizers.split(","), args.out)
    folders = run_studies(configs, args.out)
    print(regret_table(rescored(folders, configs, args.out), configs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
