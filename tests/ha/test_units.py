"""The parts of HA that need no cell: holds across members, the options, metrics, fencing."""

from __future__ import annotations

import re
from collections.abc import Iterator
from pathlib import Path

import pytest
from prometheus_client import CollectorRegistry

from tests.ha.etcd_process import ETCD, Etcd, running_etcd
from tests.ha.etcd_tls import create_etcd_pki
from wired.commands.run import ha_settings
from wired.ha.coordinator import HA_METRICS, HaMetrics
from wired.ha.elector import Elector, HaSettings
from wired.ha.etcd import EtcdClient
from wired.ha.holds import SharedRetryBook
from wired.model.desired import Ref
from wired.observability.logging import get_logger

REF = Ref("turntable1", "NORTH_CLIENT")
FINGERPRINT = (1, "SET", ("plotter1", "SyncServer"))


class Clock:
    """A settable clock."""

    def __init__(self, now: float) -> None:
        self.now = now

    def __call__(self) -> float:
        return self.now


def test_a_permanent_hold_is_adopted_by_the_next_leader() -> None:
    """A permanent failure exported by one member holds in the next while its fingerprint stays."""
    first = SharedRetryBook(clock=Clock(10.0), wall=Clock(1000.0))
    first.failed(REF, fingerprint=FINGERPRINT, reason="Bad_TypeMismatch", permanent=True)
    second = SharedRetryBook(clock=Clock(500.0), wall=Clock(1001.0))
    assert second.adopt(first.export()) == 1
    hold = second.hold(REF, FINGERPRINT)
    assert hold is not None
    assert hold.reason == "PermanentFailure"


def test_an_adopted_hold_whose_fingerprint_changed_is_dropped() -> None:
    """A hold adopted for another state of the capability is not applied: one more try."""
    first = SharedRetryBook(clock=Clock(10.0), wall=Clock(1000.0))
    first.failed(REF, fingerprint=FINGERPRINT, reason="Bad_TypeMismatch", permanent=True)
    second = SharedRetryBook(clock=Clock(0.0), wall=Clock(1000.0))
    second.adopt(first.export())
    assert second.hold(REF, (2, "SET", ("plotter1", "SyncServer"))) is None


def test_a_backoff_deadline_crosses_members_in_wall_time() -> None:
    """A backoff ends at the same wall time in the next member, whatever its monotonic clock."""
    first = SharedRetryBook(clock=Clock(10.0), wall=Clock(1000.0))
    until = first.failed(REF, fingerprint=FINGERPRINT, reason="timeout", permanent=False)
    assert until is not None
    clock = Clock(7000.0)
    second = SharedRetryBook(clock=clock, wall=Clock(1000.0))
    second.adopt(first.export())
    hold = second.hold(REF, FINGERPRINT)
    assert hold is not None
    assert hold.until == pytest.approx(7000.0 + (until - 10.0), abs=0.01)
    clock.now += 400  # the cap is 300 s
    assert second.hold(REF, FINGERPRINT) is None


def test_options_fall_back_to_the_environment_and_default_to_alone() -> None:
    """No --ha-etcd and no WIRED_HA_ETCD: no coordination; else URLs, name and lease parse."""
    assert ha_settings(None, None, None, environ={}) is None
    env = {"WIRED_HA_ETCD": "http://a:2379, http://b:2379", "WIRED_HA_LEASE": "3s"}
    settings = ha_settings(None, "box-1", None, environ=env)
    assert settings == HaSettings(("http://a:2379", "http://b:2379"), "box-1", 3.0)
    with pytest.raises(SystemExit, match="at least 2s"):
        ha_settings("http://a:2379", None, "500ms", environ={})


def test_tls_files_fall_back_to_the_environment_and_a_bad_url_is_refused(tmp_path: Path) -> None:
    """WIRED_HA_ETCD_CA/_CERT/_KEY stand in for the options (checked: the files must make TLS
    settings); an endpoint that is not http(s)://host:port exits naming it."""
    pki = create_etcd_pki(tmp_path)
    env = {
        "WIRED_HA_ETCD": "https://127.0.0.1:2379",
        "WIRED_HA_ETCD_CA": str(pki.ca),
        "WIRED_HA_ETCD_CERT": str(pki.client_cert),
        "WIRED_HA_ETCD_KEY": str(pki.client_key),
    }
    settings = ha_settings(None, "box-1", None, environ=env)
    assert settings is not None
    assert settings.tls
    assert (settings.ca_file, settings.cert_file, settings.key_file) == (
        pki.ca,
        pki.client_cert,
        pki.client_key,
    )
    given = ha_settings(None, "box-1", None, tls={"ca": pki.stranger_cert}, environ=env)
    assert given is not None
    assert given.ca_file == pki.stranger_cert
    plain = ha_settings("http://a:2379", "box-1", None, environ={})
    assert plain is not None
    assert not plain.tls
    for url in ("a:2379", "http://a", "ftp://a:2379"):
        with pytest.raises(SystemExit, match="is not an etcd client URL"):
            ha_settings(url, None, None, environ={})


def test_the_ha_metrics_table_names_exactly_what_is_exported() -> None:
    """The table under "High availability" in docs/operations.md lists the HA families."""
    registry = CollectorRegistry()
    HaMetrics(registry=registry)
    exported = {
        family.name + ("_total" if family.type == "counter" else "")
        for family in registry.collect()
    }
    assert exported == set(HA_METRICS)
    docs = Path(__file__).resolve().parents[2] / "docs" / "operations.md"
    section = docs.read_text().split("## High availability", 1)[1]
    table = section.split("**HA metrics**", 1)[1].split("\n\n", 2)[1]
    assert set(re.findall(r"^\| `(wired_[a-z_]+)`", table, flags=re.MULTILINE)) == exported


@pytest.fixture
def etcd(tmp_path: Path) -> Iterator[Etcd]:
    if ETCD is None:
        pytest.skip("no etcd binary (Debian: etcd-server)")
    with running_etcd(tmp_path) as running:
        yield running


async def test_a_leader_stops_calling_after_half_a_lease_without_renewal(etcd: Etcd) -> None:
    """Elected, the member may call; half a lease later with no renewal, it may not."""
    clock = Clock(100.0)
    settings = HaSettings((etcd.url,), "box-a", lease=4.0)
    elector = Elector(
        client=EtcdClient(settings.endpoints, timeout=1.0),
        settings=settings,
        spec=lambda: "unit",
        log=get_logger("wired.ha"),
        clock=clock,
    )
    try:
        await elector._round()
        assert elector.leads()
        assert await elector.confirm() is None
        clock.now += 1.9
        assert await elector.confirm() is None
        clock.now += 0.2  # 2.1 s: past half of the 4 s lease
        assert not elector.leads()
        assert await elector.confirm() == "LeaseRunningOut"
    finally:
        await elector.client.close()
