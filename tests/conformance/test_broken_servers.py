"""Deliberately broken SDK servers fail exactly the cases that name their fault."""

from __future__ import annotations

from pathlib import Path

import pytest

from tests.conformance.servers import (
    AddingHost,
    LiteralEndpointHost,
    MismarkingHost,
    Patch,
    SilentHost,
    StrictClearHost,
    UncheckedHost,
    UnlimitedHost,
    good_with_text,
    station,
)
from tests.integration.sdk_cell import Gripper
from wired.actor import ActorHost
from wired.conformance import Cases, RunOptions, run_conformance

UNCHECKED = {
    Cases.REFUSE_WRONG_TYPE.id,
    Cases.REFUSE_WRONG_DIRECTION.id,
    Cases.REFUSE_WRONG_ID.id,
    Cases.REFUSE_NOT_A_CAPABILITY.id,
    Cases.REFUSE_MISSING_NODE.id,
    Cases.REFUSE_UNREACHABLE.id,
    Cases.REFUSE_MISSING_MEMBER.id,
}


@pytest.mark.parametrize(
    ("host_class", "patch", "fails"),
    [
        pytest.param(UncheckedHost, None, UNCHECKED, id="lists-without-checking-the-remote"),
        pytest.param(
            AddingHost, None, {Cases.REQUIRED_REPLACES.id}, id="adds-instead-of-replacing"
        ),
        pytest.param(UnlimitedHost, None, {Cases.MAX_WIRINGS_ENFORCED.id}, id="ignores-maxwirings"),
        pytest.param(
            ActorHost, good_with_text, {Cases.REFUSAL_STATUS.id}, id="good-with-error-text"
        ),
        pytest.param(SilentHost, None, {Cases.MODEL_CHANGE_EVENT.id}, id="no-model-change-events"),
        pytest.param(
            LiteralEndpointHost, None, {Cases.ENDPOINT_FORMS.id}, id="endpoints-compared-as-written"
        ),
        pytest.param(
            StrictClearHost, None, {Cases.CLEAR_MISSING.id}, id="refuses-to-clear-a-missing-wire"
        ),
        pytest.param(
            MismarkingHost, None, {Cases.ARGUMENT_RESULTS.id}, id="marks-the-wrong-argument"
        ),
    ],
)
async def test_broken_server_fails_exactly_its_cases(
    tmp_path: Path,
    gripper: Gripper,
    host_class: type[ActorHost],
    patch: Patch | None,
    fails: set[str],
) -> None:
    """The broken station fails the cases of its fault, passes the others, and is restored."""
    async with station(tmp_path, host_class=host_class, patch=patch) as st:
        report = await run_conformance(st.url, RunOptions(write=True, remotes=[gripper.url]))
    assert {r.case.id for r in report.failures} == fails
    assert all(r.expected and r.got for r in report.failures)
    assert report.restored is True
