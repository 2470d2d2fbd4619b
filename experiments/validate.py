"""The validation of a combined experiment (issue 14): Markdown and JSON reports beside the data.

    python experiments/validate.py outputs/size_effect/combined.nc
    python experiments/validate.py combined.nc --no-placements        # skip the mask-placement re-analyses
    python experiments/validate.py combined.nc --margin 0.01 --alpha 0.05

Writes ``<stem>_validation.md`` and ``<stem>_validation.json`` beside the dataset,
the counterparts of the paper's Figs. 4-9 (PNG and PDF) into ``figures/`` there
(``dembench.viz.experiment_figures``; ``--no-figures`` skips them), and caches the mask-placement re-analyses of the runs (the e_s systematics; the
run folders are the dataset's ``run_dir``) in ``<stem>_placements.json`` there, so
a second call repeats none. The statistics are in
``dembench.measure.experiment_validation`` and ``dembench.measure.statistics``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path


def report_paths(dataset: Path) -> dict:
    """Where the reports and the placement cache of a combined dataset go."""
    stem = dataset.with_suffix("")
    return {"markdown": Path(f"{stem}_validation.md"), "json": Path(f"{stem}_validation.json"),
            "placements": Path(f"{stem}_placements.json")}


def run_folder(run_dir: str, dataset: Path) -> Path:
    """A member's folder: ``run_dir`` as given, or relative to the dataset's folder if only that exists."""
    p = Path(run_dir)
    if not p.is_absolute() and not p.exists() and (dataset.parent / p).exists():
        return dataset.parent / p
    return p


def _write_text(path: Path, text: str):
    tmp = path.with_name(path.name + f".tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", type=Path, help="the combined dataset (combined.nc, docs/experiments.md)")
    ap.add_argument("--margin", type=float, default=0.01, help="TOST equivalence margin of e_s (void ratio)")
    ap.add_argument("--alpha", type=float, default=0.05, help="level of every test")
    ap.add_argument("--min-frames", type=int, default=10, help="fewest frames of a steady window")
    ap.add_argument("--no-figures", action="store_true", help="do not draw the figures (Figs. 4-9)")
    ap.add_argument("--no-placements", action="store_true",
                    help="do not re-analyse the runs at the mask-placement family (no e_s systematics)")
    args = ap.parse_args(argv)
    if not args.dataset.exists():
        ap.error(f"dataset: {args.dataset} does not exist")
    if not args.margin > 0:
        ap.error(f"--margin: expected > 0, got {args.margin}")
    if not 0 < args.alpha < 1:
        ap.error(f"--alpha: expected in (0, 1), got {args.alpha}")

    from dembench import open_experiment
    from dembench.measure import experiment_validation as ev

    paths = report_paths(args.dataset)
    t0 = time.process_time()
    ds = open_experiment(args.dataset)
    try:
        ds = ds.load()
        placements = None
        if not args.no_placements and "run_dir" in ds:
            done = ds["complete"].values.ravel() if "complete" in ds else [True] * ds["run_dir"].size
            dirs = {str(d): run_folder(str(d), args.dataset) for d, c in zip(ds["run_dir"].values.ravel(), done)
                    if c and str(d)}
            print(f"mask-placement family: {len(ev.PLACEMENT_FAMILY)} placements x {len(dirs)} runs "
                  f"(cache {paths['placements']})", flush=True)
            found = ev.placement_family(sorted(set(dirs.values()), key=str), paths["placements"],
                                        log=lambda s: print(s, flush=True))
            placements = {name: found[str(path)] for name, path in dirs.items()}
        report = ev.validate(ds, placements, margin=args.margin, alpha=args.alpha, min_frames=args.min_frames)
        if not args.no_figures:
            from dembench.viz.experiment_figures import experiment_figures

            figures = experiment_figures(ds, args.dataset.parent / "figures",
                                         run_folder=lambda d: run_folder(d, args.dataset),
                                         split_strain=report.get("split", {}).get("split_strain"))
            report["figures"] = {k: [str(p) for p in v] for k, v in figures.items()}
    finally:
        ds.close()
    report["dataset"] = str(args.dataset)
    report["cpu_s"] = time.process_time() - t0
    _write_text(paths["json"], json.dumps(report, indent=1, allow_nan=False))
    _write_text(paths["markdown"], ev.markdown_report(report, title=f"Validation of {args.dataset.name}"))
    for c in report["claims"]:
        print(f"{c['verdict']:>12.12} | {c['claim']}")
    print(f"wrote {paths['markdown']} and {paths['json']} ({report['cpu_s']:.1f} s CPU)")
    for name, files in report.get("figures", {}).items():
        print(f"figure {name}: " + (", ".join(files) if files else "not drawn (no run folder at hand)"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
