"""The `qrnav` command line: one entry point, subcommands per job.

Bad input (a map, an argument) prints one line on stderr and exits 2; no
traceback from deep inside.
"""

from __future__ import annotations

import argparse
import sys

from .errors import QrnavError

EXIT_BAD_INPUT = 2


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # argparse's own errors: one line, exit 2
        self.exit(EXIT_BAD_INPUT, f"{self.prog}: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="qrnav", description="Probabilistic QR road-sign navigator for the TurtleBot4.")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    m = sub.add_parser("map", help="check, show and query map files")
    msub = m.add_subparsers(dest="map_command", required=True, parser_class=_Parser)
    c = msub.add_parser("check", help="validate a map file")
    c.add_argument("map", help="map file, or a built-in name (diem, grid3)")
    s = msub.add_parser("show", help="print nodes, edges and signs; --png draws the map")
    s.add_argument("map")
    s.add_argument("--png", metavar="OUT", help="write a picture of the map")
    n = msub.add_parser("next", help="the transition table entry for NODE HEADING COMMAND")
    n.add_argument("map")
    n.add_argument("node")
    n.add_argument("heading")
    n.add_argument("cmd", metavar="COMMAND")
    lay = msub.add_parser("layout", help="print a routing sign layout (YAML) toward a STOP node")
    lay.add_argument("map")
    lay.add_argument("--stop", required=True, help="the STOP node")
    lay.add_argument("--ids", action="store_true", help="payloads carry the node as sign id (C:LEFT)")
    lay.add_argument("--size", type=float, default=0.20, help="printed code size [m]")

    from .bench.cli import add_bench_parser

    add_bench_parser(sub)
    from .perception.cli import add_decode_parser

    add_decode_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) if hasattr(args, "func") else _dispatch_map(args) or 0)
    except QrnavError as exc:
        print(f"qrnav: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except BrokenPipeError:
        return 0


def _dispatch_map(args) -> int:
    from . import mapcli

    return {"check": mapcli.check, "show": mapcli.show, "next": mapcli.next_entry,
            "layout": mapcli.layout}[args.map_command](args)


if __name__ == "__main__":
    sys.exit(main())
