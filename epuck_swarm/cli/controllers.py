"""``epuck-swarm controllers``: every controller, where it comes from, what it accepts."""

from __future__ import annotations

import sys

from .common import print_json


def add_parser(sub) -> None:
    """Register the ``controllers`` subcommand."""
    p = sub.add_parser(
        "controllers",
        help="list the controllers: built-in, installed plugins, files",
        description="List every controller --algorithm can name: the built-in ones, those "
        "installed packages declare (entry-point group epuck_swarm.controllers) and those "
        "--controller loads; with each its origin (file and SHA-256), the backends it runs "
        "on, and every parameter's default, unit and allowed values. See docs/controllers.md.",
    )
    p.add_argument(
        "--controller",
        action="append",
        default=[],
        metavar="FILE.py|MODULE:ATTR",
        help="also load and list this controller (repeatable)",
    )
    p.add_argument("name", nargs="*", metavar="NAME", help="list only these (default: all)")
    p.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    p.set_defaults(func=cmd_controllers)


def cmd_controllers(args) -> int:
    """Print the controllers (a name two packages declare is a one-line error, exit 2)."""
    from .. import declarations, registry

    for ref in args.controller:
        registry.resolve(ref)
    for clash in registry.clashes():
        raise clash
    wanted = args.name or registry.names()
    listing = [declarations.describe(registry.get(n, "NAME").name) for n in wanted]
    if args.json:
        print_json({"controllers": listing})
        return 0
    for c in listing:
        _print(c)
    return 0


def _print(c: dict) -> None:
    origin = c["origin"]
    where = origin["package"] or origin["source"]
    print(f"{c['name']}  [{origin['kind']}: {where}]  backends: {', '.join(c['backends'])}")
    if origin["kind"] in ("file", "module", "plugin"):
        print(f"    file {origin['file']}  sha256 {origin['sha256']}")
    for p in c["parameters"]:
        unit = f" {p['unit']}" if p["unit"] else ""
        print(f"    {p['name']} = {p['default']!r}{unit}: {p['allowed']}")
    sys.stdout.flush()
