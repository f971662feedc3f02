"""``groundling plugins``: what was discovered, what failed and why."""

from __future__ import annotations

import argparse

from groundling.cli.common import EXIT_OK, print_json
from groundling.runtime import Runtime


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("plugins", parents=[common], help="list discovered plugins, their behaviours and beliefs")
    p.add_argument("--json", action="store_true", help="print the list as JSON")
    p.set_defaults(func=run)


def run(args: argparse.Namespace, runtime: Runtime) -> int:
    records = [r.as_dict() for r in runtime.plugins.records.values()]
    if args.json:
        print_json({"plugins": records})
        return EXIT_OK
    if not records:
        print("no plugins found (entry-point groups groundling.parsers, .perception, .actuators, .dialogue)")
    for r in records:
        dist = f"{r['distribution']} {r['version']}" if r["distribution"] else r["target"]
        print(f"{r['kind']:<11} {r['name']:<16} {r['status']:<9} {dist}")
        if r["behaviours"]:
            names = ", ".join(f"{r['name']}.{b}" for b in r["behaviours"])
            print(f"{'':<11} behaviours: {names}")
        if r["beliefs"]:
            print(f"{'':<11} beliefs: {', '.join(r['beliefs'])}")
        if r["reason"] and r["status"] != "ok":  # failed, disabled, or degraded by a hook that raised
            print(f"{'':<11} reason: {r['reason']}")
    return EXIT_OK
