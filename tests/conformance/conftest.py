"""Fixtures of the conformance tests: the SDK gripper every station's GripperClient can use."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest

from tests.integration.sdk_cell import Gripper, gripper_server


@pytest.fixture
async def gripper() -> AsyncIterator[Gripper]:
    """A started SDK gripper server (a --remote counterpart with members in ImplementedBy)."""
    async with gripper_server() as running:
        yield running
