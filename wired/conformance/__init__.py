"""The conformance kit: tells a vendor whether its OPC UA server implements the wiring model.

report = await run_conformance("opc.tcp://10.0.0.2:4840", RunOptions(write=True))

``catalogue`` lists the cases and their rules; ``read_side`` judges a scan; ``write_side``
rewires the server through ``rig`` against the counterparts of ``reference``; ``runner``
does one whole run and restores the wires it found. docs/conformance.md lists every case.
"""

from wired.conformance.catalogue import Case, Cases, Report, Result, Side, Verdict
from wired.conformance.rig import Restart
from wired.conformance.runner import RunOptions, run_conformance

__all__ = [
    "Case",
    "Cases",
    "Report",
    "Restart",
    "Result",
    "RunOptions",
    "Side",
    "Verdict",
    "run_conformance",
]
