"""The ``robogp`` command line: ``robogp demo [--robot FILE [--base-link NAME]] [--full] [--out DIR]
[--no-meshcat]``, ``robogp bench NAME [--quick] [--config FILE] [--seeds N] [--out DIR] [--resume]
[--workers N] [--ray ADDRESS] [--no-peer-runs]``, ``robogp mcpilco TASK.yaml [--out DIR] [--seed S]
[--resume]`` and ``robogp report [--benchmarks DIR] [--readme FILE]``."""

from __future__ import annotations

import argparse
import os
import shlex
import sys
from pathlib import Path

from robogp.diagrams.benches.harness import BENCHES, BenchOptions, run_bench


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="robogp", description=__doc__)
    commands = parser.add_subparsers(dest="command", required=True)
    demo = commands.add_parser("demo", help="run the UR10 (or --robot's) and cart-pole demos and write DIR/report.md")
    demo.add_argument("--robot", type=Path, default=None,
                      help="URDF of a fixed-base serial arm to run the arm demo on (then no cart-pole)")
    demo.add_argument("--base-link", default=None, help="the --robot link welded to the world")
    demo.add_argument("--full", action="store_true", help="thesis-size settings instead of the quick ones")
    demo.add_argument("--out", type=Path, default=Path("results"), help="output folder")
    demo.add_argument("--no-meshcat", action="store_true", help="skip the Meshcat recordings")
    bench = commands.add_parser("bench", help="run a benchmark and write DIR/NAME.json")
    bench.add_argument("name", choices=sorted(BENCHES))
    bench.add_argument("--quick", action="store_true",
                       help="smoke-test size (about a minute): the shipped configs/NAME_quick.yaml")
    bench.add_argument("--config", type=Path, default=None, metavar="FILE.yaml",
                       help="the bench's config dataclass as YAML (fields not given keep the "
                            "protocol's values; units in each bench's docstring); the config "
                            "run is written beside the JSON as NAME.config.yaml")
    bench.add_argument("--seeds", type=_positive_int, default=None,
                       help="Monte Carlo runs per configuration (default: the protocol's)")
    bench.add_argument("--out", type=Path, default=Path("bench_out"), help="output folder")
    bench.add_argument("--resume", action="store_true",
                       help="reuse the finished runs stored in the output folder")
    bench.add_argument("--quiet", action="store_true", help="no progress bars")
    bench.add_argument("--workers", type=_positive_int, default=os.cpu_count() or 1,
                       help="processes running Monte Carlo runs in parallel (default: the cores)")
    bench.add_argument("--ray", metavar="ADDRESS", default=None,
                       help="run the Monte Carlo runs on a Ray cluster: an address, 'auto', or "
                            "'local' for Ray's local mode (pip install 'robogp[ray]')")
    bench.add_argument("--no-peer-runs", action="store_true",
                       help="summarise only the stored runs of a peer baseline (mcpilco's TorchRL "
                            "PILCO) instead of running the missing ones")
    report = commands.add_parser("report", help="write DIR/README.md (and the README's results "
                                                "table) from the bench JSON in DIR")
    report.add_argument("--benchmarks", type=Path, default=Path("benchmarks"),
                        help="folder of the committed bench JSON files (default: benchmarks)")
    report.add_argument("--readme", type=Path, default=None,
                        help="a README.md whose results table to rewrite (default: none)")
    mcpilco = commands.add_parser("mcpilco", help="learn a policy for a task file with MC-PILCO "
                                                  "and write DIR/mcpilco.json")
    mcpilco.add_argument("task", type=Path, help="task YAML (model, period, limits, cost, ...)")
    mcpilco.add_argument("--out", type=Path, default=Path("mcpilco_out"), help="output folder")
    mcpilco.add_argument("--seed", type=int, default=0, help="the learner's seed")
    mcpilco.add_argument("--resume", action="store_true",
                         help="continue from the checkpoints in DIR/checkpoints")
    return parser


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    args = build_parser().parse_args(argv)
    command = shlex.join(["robogp", *argv])
    if args.command == "demo":
        from robogp.diagrams.demo.run import DemoOptions, run_demo  # imports Drake: not for --help
        options = DemoOptions(not args.full, args.out, not args.no_meshcat, robot=args.robot, base_link=args.base_link)
        print(f"wrote {run_demo(options, command)}")
        return 0
    if args.command == "report":
        from robogp.diagrams.benches.report import write_report
        for path in write_report(args.benchmarks, args.readme):
            print(f"wrote {path}")
        return 0
    if args.command == "mcpilco":
        from robogp.diagrams.mcpilco_task import run_task  # imports Drake: not for --help
        print(f"wrote {run_task(args.task, args.out, args.seed, args.resume, progress=True)}")
        return 0
    options = BenchOptions(quick=args.quick, seeds=args.seeds, out=args.out,
                           resume=args.resume, quiet=args.quiet, workers=args.workers, ray=args.ray,
                           peer_runs=not args.no_peer_runs, config=args.config)
    try:
        path = run_bench(args.name, options, command=command)
    except KeyboardInterrupt:
        print(f"interrupted: the finished runs are kept under {args.out}; "
              "run the same command with --resume to continue", file=sys.stderr)
        return 130
    print(f"wrote {path}")
    return 0


def _positive_int(text: str) -> int:
    value = int(text)
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text}")
    return value


if __name__ == "__main__":
    sys.exit(main())
