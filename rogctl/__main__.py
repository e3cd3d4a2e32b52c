"""``python -m rogctl`` and the ``rogctl`` console script: the command line of :mod:`rogctl.cli`.

Light on purpose: every process-pool worker runs its parent's main script again before its first
task (multiprocessing prepares a worker so, forked from the forkserver too), and a script that
imported the CLI at its top would cost each worker ~0.25 s of typer and rich before its first route.
The CLI is imported when :func:`main` is called.
"""

import sys

#: The commands that fan routes out over the process pool, and the options that say whether they will.
ROUTE_STAGES = ("evaluate", "collect", "diagnose")
_POOL_OPTIONS = ("--workers", "--backend")


def start_route_workers_early(argv: list[str]) -> None:
    """Start the process pool's forkserver now if ``argv`` (the arguments after ``rogctl``) runs a
    route stage on the pool, before the CLI is imported.

    The server's warm-up (:mod:`rogctl.core.warmup`, ~1 s) is what a pooled stage's first route waits
    for; begun here, it overlaps the ~0.15 s in which this process imports typer, rich and the
    commands, on the other core. Only a hint: the command itself reads the same options with typer
    and makes the same call if this did not (``start_route_workers``), and arguments this does not
    understand (``--help``, a ``--workers`` that is not a positive number) start nothing here."""
    if not argv or argv[0] not in ROUTE_STAGES or "--help" in argv:
        return
    options: dict[str, str] = {}
    args = iter(argv[1:])
    for arg in args:
        name, eq, value = arg.partition("=")
        if name in _POOL_OPTIONS:
            options[name] = value if eq else next(args, "")
    workers = options.get("--workers")
    if workers is not None and not (workers.isdigit() and int(workers) > 0):
        return
    from rogctl.core.parallel import start_worker_server_for

    start_worker_server_for(options.get("--backend", "local"), int(workers) if workers else None)


def main() -> None:
    start_route_workers_early(sys.argv[1:])
    from rogctl.cli import run

    run()


if __name__ == "__main__":
    main()
