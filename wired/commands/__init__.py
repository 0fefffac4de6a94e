"""The commands of ``wired``: one module each, holding the whole behaviour of its command.

``wired.commands.<name>`` is ``wired <name>``. Each module has ``SUMMARY`` (its line in
``wired --help``), ``add_arguments(parser)`` (what it does and its options, shown by
``wired --help`` and ``wired <name> --help``) and ``main(argv)``, which parses the command's
arguments and returns its exit code; the work itself is a Python function taking plain
values (``plan_once``, ``apply_once``, ``run_daemon``, ...), so it can be called and tested
without the command line. What several commands share is named for what it is:
``arguments`` (parsers, the daemon's port) and ``connections`` (a spec's servers as the
OPC UA client reaches them).

    validate   check a spec file
    plan       discover and show what apply would do
    apply      plan, then call the Wiring endpoints
    run        the reconciliation daemon (its composition root: ``run.run_daemon``)
    status     ask a running daemon for its status
    discover   recover a cell's architecture
    export     write a spec of the wiring as it is
    conformance  check a server against the wiring model
    sim        run the simulated production cell
    certs      make a test PKI
    demo       the embedded default, end to end
"""

COMMANDS = (
    "validate",
    "plan",
    "apply",
    "run",
    "status",
    "discover",
    "export",
    "conformance",
    "sim",
    "certs",
    "demo",
)
"""The commands, in the order ``wired --help`` lists them."""
