"""Wiring a running cell from outside, as any OPC UA client would: SetWiring on each turntable.

This is what the demo does before the daemon exists, with a plain asyncua client and the
NodeIds the cell reports. It is not the daemon's actuator and shares nothing with it.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from dataclasses import dataclass

from asyncua import Client, ua

from wired.sim.cell import SimulatedCell
from wired.sim.right_wiring import PlannedWire


@dataclass(frozen=True, slots=True)
class WiringResult:
    """What one SetWiring call answered."""

    planned: PlannedWire
    status: str
    """The status code's name: ``Good``, ``BadTypeMismatch``, ..."""

    @property
    def ok(self) -> bool:
        """Whether the wire was set."""
        return self.status == "Good"


async def call_wiring(client: Client, object_id: str, method_id: str, *args: str) -> str:
    """Call SetWiring or ClearWiring; the name of the status code it answered."""
    request = ua.CallMethodRequest()
    request.ObjectId = ua.NodeId.from_string(object_id)
    request.MethodId = ua.NodeId.from_string(method_id)
    request.InputArguments = [ua.Variant(arg, ua.VariantType.String) for arg in args]
    [result] = await client.uaclient.call([request])
    return str(result.StatusCode.name)


async def apply_plan(
    cell: SimulatedCell, plan: Sequence[PlannedWire] | None = None, *, call_timeout: float = 5.0
) -> list[WiringResult]:
    """Set each planned wire (default: the correct plan) through its turntable's SetWiring."""
    plan = list(cell.plan() if plan is None else plan)
    results = []
    for turntable in dict.fromkeys(p.turntable for p in plan):
        endpoint = await cell.wiring(turntable)
        async with Client(endpoint.url, timeout=call_timeout) as client:
            for planned in (p for p in plan if p.turntable == turntable):
                async with asyncio.timeout(call_timeout):
                    status = await call_wiring(
                        client,
                        endpoint.object_id,
                        endpoint.set_wiring_id,
                        *cell.wire_arguments(planned),
                    )
                results.append(WiringResult(planned, status))
    return results
