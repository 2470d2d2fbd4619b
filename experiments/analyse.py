"""Analyse an existing run directory: bands, masks, local measures -> local.nc (and the views).

    python experiments/analyse.py outputs/biaxial/2026-12-16_13-00-00
    python experiments/analyse.py <run dir> --force --exact-every 5 --no-fabric
    python experiments/analyse.py <run dir> --record-every 5 --field strain

Writes, through temporary names, ``local.nc`` (docs/local-measures.md, "The run
analysis"), ``biaxial.png`` with the local panels, ``run.rrd`` with the
analysis views and ``analysis.json`` (options, timings). Idempotent: a run
already analysed with the same options and frames is left as it is (``--force``
redoes it). The main job (experiments/biaxial.py) runs the same step after the
run and on resume unless ``output.analysis=false``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def main(argv=None) -> int:
    from dembench.io.runfolder import RunFolderBusy, RunLock
    from dembench.measure.analysis import RunAnalysis, analyse_run

    defaults = RunAnalysis().options()
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir", type=Path)
    ap.add_argument("--force", action="store_true", help="redo even when local.nc is up to date")
    ap.add_argument("--no-figure", dest="figure", action="store_false")
    ap.add_argument("--no-recording", dest="recording", action="store_false")
    ap.add_argument("--record-every", type=int, default=None,
                    help="log every k-th frame into run.rrd (default: the run's output.record_every)")
    ap.add_argument("--rotation-range", type=float, default=None, help="rad (default: the run's)")
    ap.add_argument("--progress", dest="progress", action="store_true", default=None)
    ap.add_argument("--no-progress", dest="progress", action="store_false")
    ap.add_argument("--no-fabric", dest="fabric", action="store_false", default=defaults["fabric"])
    for name, value in defaults.items():
        if isinstance(value, bool):
            continue
        ap.add_argument("--" + name.replace("_", "-"), type=type(value), default=value,
                        help=f"RunAnalysis {name} (default {value})")
    args = ap.parse_args(argv)
    out_cfg = _run_output_config(args.run_dir)
    options = {k: getattr(args, k) for k in defaults}
    # The run's own process rewrites run.rrd and biaxial.png while it runs: analyse a
    # folder only while holding it, and only a finished run.
    try:
        with RunLock(args.run_dir):
            if not _finished(args.run_dir):
                print(f"{args.run_dir}: the run has not finished (status.json: done is not "
                      f"true); resume it with experiments/biaxial.py resume={args.run_dir}, "
                      f"which analyses it at the end", file=sys.stderr)
                return 2
            status = analyse_run(args.run_dir, force=args.force, progress=args.progress,
                                 figure=args.figure, recording=args.recording,
                                 record_every=args.record_every or out_cfg.get("record_every", 1),
                                 rotation_range=args.rotation_range
                                 or out_cfg.get("rotation_range", 0.3), **options)
    except RunFolderBusy as exc:
        print(f"{args.run_dir}: {exc}", file=sys.stderr)
        return 2
    t = status["timings_wall_cpu_s"]
    what = "up to date, nothing redone" if status.get("skipped") else "analysed"
    print(f"{args.run_dir}: {what}; {status['n_frames']} frames, outputs {status['outputs']}, "
          f"wall {t['total'][0]:.1f} s, CPU {t['total'][1]:.1f} s "
          f"({', '.join(f'{k} {v[0]:.1f} s' for k, v in t.items() if k != 'total')})"
          + (f"; notes: {status['notes']}" if status["notes"] else ""))
    return 0


def _finished(run_dir: Path) -> bool:
    try:
        return bool(json.loads((run_dir / "status.json").read_text()).get("done"))
    except (OSError, ValueError):
        return False


def _run_output_config(run_dir: Path) -> dict:
    """The run's stored output settings (record_every, rotation_range), if it has a config.yaml."""
    path = run_dir / "config.yaml"
    if not path.exists():
        return {}
    try:
        import yaml

        cfg = yaml.safe_load(path.read_text()) or {}
    except (ImportError, ValueError):
        return {}
    out = cfg.get("output") or {}
    return {k: out[k] for k in ("record_every", "rotation_range") if k in out}


if __name__ == "__main__":
    sys.exit(main())
