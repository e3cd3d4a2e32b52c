"""``python -m rogctl`` and the ``rogctl`` console script: the command line of :mod:`rogctl.cli`.

Light on purpose: every process-pool worker runs its parent's main script again before its first
task (multiprocessing prepares a worker so, forked from the forkserver too), and a script that
imported the CLI at its top would cost each worker ~0.25 s of typer and rich before its first route.
The CLI is imported when :func:`main` is called.
"""


def main() -> None:
    from rogctl.cli import run

    run()


if __name__ == "__main__":
    main()
