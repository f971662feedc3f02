"""Entry point of the ``groundling`` command: options, plugin discovery, dispatch."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import os
import sys
import typing

from groundling import __version__
from groundling.cli import daemon, plugins, security, trees
from groundling.cli.common import EXIT_BAD_INPUT, BadInput, CommandGroups
from groundling.config import Config, ConfigError, load_config
from groundling.runtime import Runtime

log = logging.getLogger("groundling")


def _common_options() -> argparse.ArgumentParser:
    """Options every command takes, before or after the command name."""
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument("--config", metavar="FILE", default=argparse.SUPPRESS, help="YAML config file (default: $GROUNDLING_CONFIG, else built-in defaults)")
    common.add_argument(
        "--robot", metavar="NAME", default=argparse.SUPPRESS, help="robot name, the bus prefix groundling/<robot>/ (default from config: gambit)"
    )
    common.add_argument(
        "-p",
        dest="plugin_options",
        metavar="no:NAME",
        action="append",
        default=argparse.SUPPRESS,
        help="disable plugin NAME, as pytest's -p no:NAME (repeatable)",
    )
    common.add_argument(
        "--disable-plugin",
        dest="disable_plugins",
        metavar="NAME",
        action="append",
        default=argparse.SUPPRESS,
        help="disable plugin NAME (repeatable; also $GROUNDLING_DISABLE_PLUGINS=a,b)",
    )
    common.add_argument(
        "--insecure",
        action="store_true",
        default=argparse.SUPPRESS,
        help="allow plain (non-TLS, unauthenticated) endpoints beyond loopback (see docs/security.md)",
    )
    common.add_argument("-v", "--verbose", action="count", default=argparse.SUPPRESS, help="more log output")
    common.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="warnings and errors only")
    return common


def _disabled(options: argparse.Namespace) -> list[str]:
    names = [n for item in getattr(options, "disable_plugins", []) for n in item.split(",") if n]
    for item in getattr(options, "plugin_options", []):
        if not item.startswith("no:") or len(item) == 3:
            raise BadInput(f"-p expects no:NAME to disable a plugin, got {item!r}")
        names.append(item[3:])
    return names


def _configure_logging(options: argparse.Namespace) -> None:
    level = logging.INFO
    if getattr(options, "quiet", False):
        level = logging.WARNING
    if getattr(options, "verbose", 0):
        level = logging.DEBUG
    logging.basicConfig(stream=sys.stderr, level=level, format="groundling: %(levelname)s: %(message)s")


def _load_config(options: argparse.Namespace) -> Config:
    path = getattr(options, "config", None) or os.environ.get("GROUNDLING_CONFIG") or None
    config = load_config(path)
    robot = getattr(options, "robot", None)
    if robot is not None:
        config = Config(**{**config.__dict__, "robot": robot})
    if getattr(options, "insecure", False):  # the flag can only loosen what the file says
        config.bus = dataclasses.replace(config.bus, insecure=True)
    return config


class PluginCommands(argparse._SubParsersAction):
    """Sub-commands whose new parsers take ``common_parents`` first.

    While the plugins add their commands (``groundling_add_commands``), the
    top-level action and the shared groups carry the common options here, so a
    plugin's command accepts ``--config``, ``-p no:NAME`` ... as the core's do,
    without the plugin knowing them.
    """

    common_parents: tuple[argparse.ArgumentParser, ...] = ()

    def add_parser(self, name: str, **kwargs: typing.Any) -> argparse.ArgumentParser:
        if self.common_parents:
            kwargs["parents"] = [*self.common_parents, *kwargs.get("parents", [])]
        return super().add_parser(name, **kwargs)


def build_parser(runtime: Runtime, common: argparse.ArgumentParser) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="groundling",
        parents=[common],
        description="A plugin-based agent framework for language-grounded robots.",
        epilog="Exit status: 0 success, 1 task failed, 2 bad input.",
    )
    parser.add_argument("--version", action="version", version=f"groundling {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True, action=PluginCommands)
    for module in (plugins, trees, daemon, security):
        module.add(subparsers, common)
    groups = CommandGroups(
        subparsers,
        {
            name: subparsers.add_parser(name, parents=[common], help=text).add_subparsers(
                dest=f"{name}_command", metavar="WHAT", required=True, action=PluginCommands
            )
            for name, text in (("train", "train a model (added by plugins)"), ("eval", "evaluate on a data set (added by plugins)"))
        },
    )
    actions = [a for a in (subparsers, *groups.values()) if isinstance(a, PluginCommands)]
    for action in actions:  # plugin commands take the same common options as the core's
        action.common_parents = (common,)
    try:
        runtime.plugins.call("groundling_add_commands", subparsers=subparsers, groups=groups)
    finally:
        for action in actions:
            action.common_parents = ()
    return parser


def main(argv: typing.Sequence[str] | None = None) -> int:
    """Run the command line; returns (and, as a script, exits with) the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    common = _common_options()
    early, _ = common.parse_known_args(argv)
    _configure_logging(early)
    try:
        runtime = Runtime.create(_load_config(early), disable=_disabled(early))
    except (BadInput, ConfigError) as exc:
        print(f"groundling: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    try:
        args = build_parser(runtime, common).parse_args(argv)
        if not hasattr(args, "func"):  # a plugin's command hook failed half way through
            raise BadInput(f"command {args.command!r} is not usable: its plugin failed while adding it (see the warning above)")
        return int(args.func(args, runtime))
    except (BadInput, ConnectionError) as exc:  # ConnectionError: a bus that cannot or may not open
        print(f"groundling: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        if exc.filename is None:  # not about a file the user named: a real fault, with its traceback
            raise
        # a file a command was told to read or write (an --out folder holding other files, no permission ...)
        print(f"groundling: error: {exc.filename}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130
    finally:
        runtime.close()


if __name__ == "__main__":
    sys.exit(main())
