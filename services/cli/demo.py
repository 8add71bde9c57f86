"""`tcopt demo` (what `make demo` runs): the whole service on this machine, end to end.

Starts the stack on the embedded default, submits a small reaching sweep (a few of the
seed's original targets, both solvers), prints where to look (API, dashboard, token), follows
the sweep to its end and prints its summary: the seed's Fig. 4 numbers for these targets.
Then it keeps the stack up, so that a newcomer ends up looking at the finished sweep in the
dashboard, until Ctrl-C; `--exit` stops at the end instead (scripts, tests).
"""

from __future__ import annotations

from services.cli import CLIError
from services.cli.client import follow
from services.cli.http import Api
from services.cli.text_views import sweep_lines
from services.cli.up import (
    Stack,
    announce,
    run_until_interrupted,
    settings_from,
    stack_options,
    stop_on_signals,
)


def cmd_demo(args) -> int:
    # Imported here: loading core's scenarios takes ~1.5 s, which every `tcopt` call would pay.
    from core.scenarios.targets import original_targets

    if not 1 <= args.targets <= 100:
        raise CLIError("--targets must be in [1, 100]")
    stop_on_signals()
    settings = settings_from(args)
    token, token_file = settings.ensure_token()
    with Stack(settings, workers=args.workers, dashboard=not args.no_dashboard) as stack:
        print(f"tcopt demo: starting the API and {args.workers} worker(s) ...")
        stack.start(token)
        stack.wait_for_api()
        announce(stack, token_file)
        api = Api(stack.api_url, token)
        targets = original_targets()[: args.targets].tolist()
        sweep = api.post(
            "/sweeps",
            {"name": f"demo: {args.targets} original targets", "targets": targets,
             "solvers": ["bo", "cmaes"], "budget": args.budget, "seed": 0},
        )  # fmt: skip
        print(f"tcopt demo: sweep {sweep['id']}, {len(sweep['study_ids'])} studies; from another "
              f"shell: tcopt status --sweep {sweep['id']} --follow")  # fmt: skip
        done = follow(api, f"/sweeps/{sweep['id']}", sweep=True)
        print("\n".join(sweep_lines(done)))
        print(f"tcopt demo: export with  tcopt export {sweep['id']} --format csv")
        if not args.exit:
            print(what_to_open(stack.dashboard_url, sweep["id"]))
            run_until_interrupted(stack)
    return 0


def what_to_open(dashboard_url: str | None, sweep_id: int) -> str:
    """The closing lines: where the finished sweep is to be seen."""
    if dashboard_url is None:
        return "tcopt demo: the API stays up; Ctrl-C stops everything"
    return "\n".join([
        f"tcopt demo: done. Open {dashboard_url} in a browser: it shows the newest entry,",
        f"  'sweep {sweep_id}' of its 'Open' menu: the targets coloured by case and both solvers'",
        "  per-case costs. Pick one of its studies for the cost of every evaluation and the",
        "  robot's 3-D replay.",
        "tcopt demo: the stack stays up for the dashboard; Ctrl-C stops everything",
    ])


def register(subparsers) -> None:
    p = subparsers.add_parser("demo", help="start the stack and run a small reaching sweep")
    stack_options(p, workers=2)
    p.add_argument("--targets", type=int, default=3, help="first N original targets (3)")
    p.add_argument("--budget", type=int, default=20, help="evaluations per study (20)")
    p.add_argument("--exit", action="store_true",
                   help="stop the stack when the sweep ends (default: keep it up for the "
                        "dashboard until Ctrl-C)")
    p.set_defaults(func=cmd_demo)
