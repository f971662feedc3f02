"""``groundling security init``: the CA, certificates, passwords and configs of a secure deployment."""

from __future__ import annotations

import argparse
from pathlib import Path

from groundling.cli.common import EXIT_OK, BadInput, note, print_json
from groundling.runtime import Runtime
from groundling.security import profiles


def add(subparsers: argparse._SubParsersAction, common: argparse.ArgumentParser) -> None:
    p = subparsers.add_parser("security", parents=[common], help="secure the bus: certificates, passwords, access control")
    sub = p.add_subparsers(dest="security_command", metavar="COMMAND", required=True)
    s = sub.add_parser(
        "init",
        parents=[common],
        help="write a CA, certificates, passwords and arm/learner/operator configs",
        description="Write a secure deployment into DIR: mutual TLS, user/password and role-based access "
        "control for the arm, the learner and an operator (see docs/security.md).",
    )
    s.add_argument("dir", metavar="DIR", help="folder to write into (made 0700 if new)")
    s.add_argument("--arm-host", default="127.0.0.1", metavar="H", help="host name or address the arm listens on and peers dial (default 127.0.0.1)")
    s.add_argument("--learner-host", default="127.0.0.1", metavar="H", help="host name or address of the learner (default 127.0.0.1)")
    s.add_argument("--arm-port", type=int, default=profiles.ARM_PORT, metavar="P", help=f"the arm's TLS port (default {profiles.ARM_PORT})")
    s.add_argument("--learner-port", type=int, default=profiles.LEARNER_PORT, metavar="P", help=f"the learner's TLS port (default {profiles.LEARNER_PORT})")
    s.add_argument("--force", action="store_true", help="replace files that exist (new keys: every peer needs the new files)")
    s.add_argument("--json", action="store_true", help="print the files written as JSON")
    s.set_defaults(func=init)


def init(args: argparse.Namespace, runtime: Runtime) -> int:
    try:
        deployment = profiles.Deployment(
            robot=runtime.config.robot, arm_host=args.arm_host, learner_host=args.learner_host, arm_port=args.arm_port, learner_port=args.learner_port
        )
    except ValueError as exc:
        raise BadInput(str(exc)) from None
    folder = Path(args.dir)
    try:
        written = profiles.write(deployment, folder, force=args.force)
    except FileExistsError as exc:
        raise BadInput(str(exc)) from None
    except OSError as exc:
        raise BadInput(f"{exc.filename or folder}: cannot write: {exc.strerror}") from None
    for role in profiles.ROLES:
        note(f"{role}: {profiles.WHAT[role].format(dir=folder)}")
    note(f"keep {folder / 'ca.key'} off the robots (it signs new certificates); keys and passwords are 0600")
    if args.json:
        print_json(
            {
                "dir": str(folder.resolve()),
                "robot": deployment.robot,
                "files": sorted(p.name for p in written),
                "configs": {role: str((folder / f"{role}.yaml").resolve()) for role in profiles.ROLES},
            }
        )
    return EXIT_OK
