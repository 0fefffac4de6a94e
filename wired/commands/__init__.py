"""The commands of ``wired``: one module each, holding the whole behaviour of its command.

``wired.commands.<name>`` is ``wired <name>``: its ``add_arguments(parser)`` says what it
does and declares its options (``wired <name> --help``; ``wired.cli`` puts them in its
tree), and its ``main(argv)`` parses them and returns the exit code. The work itself is a
Python function of plain values (``validate``, ``plan_once``, ``apply_once``,
``run_daemon``, ``status_command``, ``discover_main``, ...), to be called and tested
without the command line. ``run.run_daemon`` is the daemon's composition root. What
several commands share is named for what it is: ``arguments`` (the parsers, the daemon's
port) and ``connections`` (a spec's servers as the OPC UA client reaches them).
"""

COMMANDS = {
    "validate": "check a spec file",
    "plan": "discover and show what apply would do",
    "apply": "plan, then call the Wiring endpoints",
    "run": "the reconciliation daemon",
    "status": "ask a running daemon for its status",
    "discover": "recover a cell's architecture",
    "export": "write a spec of the wiring as it is",
    "conformance": "check a server against the wiring model",
    "types": "the published capability types; check a vendor's type files",
    "sim": "run the simulated production cell",
    "certs": "make a test PKI (CA, certificates, trust list)",
    "demo": "the embedded default, end to end",
}
"""Each command and its line in ``wired --help``, in that order (kept here, not in the
modules, so that ``wired --help`` imports none of them)."""
