"""The ``grains`` command line: ``grains demo``, ``grains info``."""

from __future__ import annotations

import argparse
import sys

import grains


def _has_testbed() -> bool:
    return hasattr(grains._grains, "SettledBed")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="grains", description="GRAINS: haptic proximity sensing in granular media")
    sub = parser.add_subparsers(dest="command", required=True)
    demo = sub.add_parser("demo", help="run a detection demo and write a plot")
    demo.add_argument(
        "--source",
        choices=["auto", "testbed", "generated"],
        default="auto",
        help="testbed: a probe spirals towards a buried cylinder in the simulated bed; "
        "generated: a replay on a formula stream (default: testbed when built with it)",
    )
    demo.add_argument("--out", default="out", help="folder for the plot (default: out)")
    demo.add_argument("--seed", type=int, default=0)
    sub.add_parser("info", help="print the version and what the extension was built with")
    args = parser.parse_args(argv)
    if args.command == "info":
        print(f"grains {grains.__version__}; test bed: {'yes' if _has_testbed() else 'no'}")
        return 0
    source = args.source
    if source == "auto":
        source = "testbed" if _has_testbed() else "generated"
    try:
        if source == "generated":
            from grains.demo import replay_generated

            replay_generated(args.out, seed=args.seed)
        else:
            from grains.testbed.demo import testbed_demo

            testbed_demo(args.out, seed=args.seed)
    except grains.GrainsError as exc:
        print(f"grains: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("grains: interrupted", file=sys.stderr)
        return 130
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
