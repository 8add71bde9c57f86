"""`tcopt token create|list|revoke`: named API tokens, on the deployment's database.

Like `tcopt report`, these read and write the database directly (DATABASE_URL, else the data
folder's SQLite, or `--db URL`), so whoever holds the database holds the tokens; the API
needs no admin endpoint for them. The database is brought to the newest schema first, as
every start-up path does. TCOPT_API_TOKEN stays the admin's token and is not listed here.
"""

from __future__ import annotations

from services.cli import CLIError, deployment_db


def cmd_create(args) -> int:
    from services.store.db import session_scope
    from services.store.tokens import TokenError, create_token

    try:
        with session_scope(deployment_db(args), write=True) as session:
            token = create_token(session, args.name, read_only=args.read_only)
    except TokenError as exc:
        raise CLIError(str(exc)) from None
    rights = "read-only" if args.read_only else "read-write (own work)"
    print(f"token {args.name} created, {rights}. It is shown once, here; only its hash is "
          "stored. Send it as `Authorization: Bearer <token>` (the CLI: TCOPT_API_TOKEN):")
    print(token)
    return 0


def _when(moment) -> str:
    return "-" if moment is None else moment.strftime("%Y-%m-%d %H:%M:%S UTC")


def cmd_list(args) -> int:
    from services.store.db import session_scope
    from services.store.tokens import list_tokens

    with session_scope(deployment_db(args)) as session:
        tokens = list_tokens(session)
    if not tokens:
        print("no named tokens (the admin's is TCOPT_API_TOKEN)")
        return 0
    print(f"{'name':24} {'rights':10} {'created':24} revoked")
    for t in tokens:
        rights = "read-only" if t.read_only else "read-write"
        print(f"{t.name:24} {rights:10} {_when(t.created_at):24} {_when(t.revoked_at)}")
    return 0


def cmd_revoke(args) -> int:
    from services.store.db import session_scope
    from services.store.tokens import TokenError, revoke_token

    try:
        with session_scope(deployment_db(args), write=True) as session:
            info = revoke_token(session, args.name)
    except TokenError as exc:
        raise CLIError(str(exc)) from None
    print(f"token {info.name} revoked at {_when(info.revoked_at)}; the API refuses it (401). "
          "Its studies and sweeps keep it as owner.")
    return 0


def register(subparsers) -> None:
    token = subparsers.add_parser("token", help="named API tokens (on the database)")
    commands = token.add_subparsers(dest="token_command", required=True)
    db_help = "database URL (default: DATABASE_URL or the data folder)"

    p = commands.add_parser("create", help="add a token; prints it once, on the last line")
    p.add_argument("name", help="1-64 of a-z, 0-9, '-', '_' (never reused)")
    p.add_argument("--read-only", action="store_true", help="GET only")
    p.add_argument("--db", help=db_help)
    p.set_defaults(func=cmd_create)

    p = commands.add_parser("list", help="names, rights, created and revoked (no secrets)")
    p.add_argument("--db", help=db_help)
    p.set_defaults(func=cmd_list)

    p = commands.add_parser("revoke", help="refuse a token from now on")
    p.add_argument("name")
    p.add_argument("--db", help=db_help)
    p.set_defaults(func=cmd_revoke)
