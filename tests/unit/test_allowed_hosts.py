"""The names the daemon's port answers to, and the other sites' requests it refuses (pure)."""

from __future__ import annotations

import pytest

from wired.commands.run import allowed_hosts
from wired.observability.guard import (
    AllowedHosts,
    Authority,
    BadHost,
    allowed_host,
    cross_site_refusal,
    parse_authority,
    parse_origin,
)
from wired.web.auth import EditPolicy, edit_policy, page_link

LOOPBACK = ("127.0.0.1", 9464)
NONE = AllowedHosts()


@pytest.mark.parametrize(
    "host",
    ["127.0.0.1:9464", "localhost:9464", "LOCALHOST:9464", "localhost.:9464", "[::1]:9464"],
)
def test_a_loopback_listener_answers_to_the_loopback_names_with_its_port(host: str) -> None:
    """On loopback, localhost, 127.0.0.1 and [::1] with the port are allowed."""
    assert NONE.host_refusal(host, local=LOOPBACK) is None


@pytest.mark.parametrize(
    "host",
    [
        "rebind.attacker.example:9464",
        "127.0.0.1:9465",
        "localhost",  # port 80
        "127.0.0.2:9464",
        "localhost.attacker.example:9464",
        "user@127.0.0.1:9464",
        "127.0.0.1:9464/x",
        "",
        None,
    ],
)
def test_every_other_host_is_refused_naming_the_option(host: str | None) -> None:
    """A rebinding name, another port or a malformed Host is refused, naming --allowed-host."""
    refusal = NONE.host_refusal(host, local=LOOPBACK)
    assert refusal is not None
    if host:
        assert "--allowed-host" in refusal


def test_off_loopback_only_the_address_reached_is_allowed() -> None:
    """On 10.0.0.5 (or 0.0.0.0, reached there) the address with the port; no loopback names."""
    local = ("10.0.0.5", 9464)
    assert NONE.host_refusal("10.0.0.5:9464", local=local) is None
    assert NONE.host_refusal("localhost:9464", local=local) is not None
    assert NONE.host_refusal("wired.plant.example:9464", local=local) is not None


def test_an_ipv4_mapped_local_address_is_its_ipv4_one() -> None:
    """A dual-stack socket's ::ffff:127.0.0.1 is 127.0.0.1, so its loopback names apply."""
    assert NONE.host_refusal("localhost:9464", local=("::ffff:127.0.0.1", 9464)) is None


def test_allowed_names_match_any_port_unless_they_name_one() -> None:
    """NAME allows the name on any port (a proxy's, none at all); NAME:PORT only that port."""
    hosts = AllowedHosts.of(["Wired.Plant.Example", "box-1:8080"])
    local = ("10.0.0.5", 9464)
    assert hosts.host_refusal("wired.plant.example", local=local) is None
    assert hosts.host_refusal("wired.plant.example:443", local=local) is None
    assert hosts.host_refusal("box-1:8080", local=local) is None
    assert hosts.host_refusal("box-1:9464", local=local) is not None


def test_an_origin_is_checked_against_the_names_never_its_request_host() -> None:
    """The page's own origin passes; another site's, a rebinding one and "null" do not."""
    hosts = AllowedHosts.of(["wired.plant.example"])
    assert hosts.origin_refusal("http://127.0.0.1:9464", local=LOOPBACK) is None
    assert hosts.origin_refusal("https://wired.plant.example", local=LOOPBACK) is None
    for origin in ("http://rebind.attacker.example:9464", "http://127.0.0.1:8080", "null"):
        refusal = hosts.origin_refusal(origin, local=LOOPBACK)
        assert refusal is not None
        assert "--allowed-host" in refusal


def test_origins_take_their_schemes_port() -> None:
    """An origin without a port is on 80 (http) or 443 (https); others are not web origins."""
    assert parse_origin("https://a.example") == Authority("a.example", 443)
    assert parse_origin("http://[::1]:9464") == Authority("::1", 9464)
    assert parse_origin("file://") is None
    assert parse_origin("null") is None


def test_authorities_are_parsed_like_a_browser_writes_them() -> None:
    """IPv6 in brackets, IP literals canonical, names in lower case without a final dot."""
    assert parse_authority("[0:0:0:0:0:0:0:1]:80") == Authority("::1", 80)
    assert parse_authority("Box.Example.:1") == Authority("box.example", 1)
    assert parse_authority("box:99999") is None
    assert str(Authority("::1", 9464)) == "[::1]:9464"


def test_a_bad_allowed_host_is_refused() -> None:
    """--allowed-host takes NAME or NAME:PORT, nothing with a path, user or scheme."""
    for bad in ("", "http://x", "x/y", "a@b", "x:port"):
        with pytest.raises(BadHost):
            allowed_host(bad)


def test_the_cli_takes_allowed_hosts_from_the_option_else_the_environment() -> None:
    """--allowed-host wins; else WIRED_ALLOWED_HOSTS, comma-separated; a bad one exits."""
    environ = {"WIRED_ALLOWED_HOSTS": "wired.plant.example, box-1:9464,"}
    assert allowed_hosts(["a.example"], environ=environ) == ("a.example",)
    assert allowed_hosts(None, environ=environ) == ("wired.plant.example", "box-1:9464")
    assert allowed_hosts(None, environ={}) == ()
    with pytest.raises(SystemExit, match="--allowed-host: 'http://x'"):
        allowed_hosts(["http://x"], environ={})


@pytest.mark.parametrize(
    ("method", "headers", "refused"),
    [
        ("GET", {}, False),  # not a browser, or one without Fetch Metadata
        ("POST", {"Sec-Fetch-Site": "same-origin"}, False),
        ("GET", {"Sec-Fetch-Site": "none", "Sec-Fetch-Mode": "navigate"}, False),
        (
            "GET",
            {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"},
            False,
        ),
        (
            "GET",
            {
                "Sec-Fetch-Site": "cross-site",
                "Sec-Fetch-Mode": "navigate",
                "Sec-Fetch-Dest": "document",
            },
            False,
        ),
        (
            "GET",
            {
                "Sec-Fetch-Site": "cross-site",
                "Sec-Fetch-Mode": "navigate",
                "Sec-Fetch-Dest": "iframe",
            },
            True,
        ),
        ("GET", {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "no-cors"}, True),
        ("GET", {"Sec-Fetch-Site": "same-site", "Sec-Fetch-Mode": "cors"}, True),
        ("POST", {"Sec-Fetch-Site": "cross-site", "Sec-Fetch-Mode": "navigate"}, True),
    ],
)
def test_another_sites_request_is_refused_but_a_link_to_the_page(
    method: str, headers: dict[str, str], refused: bool
) -> None:
    """Fetch Metadata from another site: a top-level GET navigation passes, nothing else."""
    assert (cross_site_refusal(method, headers) is not None) is refused


def test_edits_always_need_a_token_made_at_start_on_loopback() -> None:
    """--allow-edit on loopback without a token file gets a random token; none passes without."""
    policy = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    other = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    assert policy.generated
    assert len(policy.token or "") >= 32
    assert policy.token != other.token
    assert policy.token_required
    assert not policy.accepts(None)
    assert not policy.accepts("Bearer wrong")
    assert not policy.accepts(f"Basic {policy.token}")
    assert policy.accepts(f"Bearer {policy.token}")
    with pytest.raises(ValueError, match="needs a token"):
        EditPolicy(allowed=True)
    assert not EditPolicy(allowed=False).accepts("Bearer anything")


def test_the_link_carries_the_made_token_in_its_fragment() -> None:
    """The printed link is the page's URL with #token= (never sent to a server)."""
    policy = edit_policy(host="127.0.0.1", allow_edit=True, token_file=None)
    assert page_link(host="127.0.0.1", port=9464, policy=policy) == (
        f"http://127.0.0.1:9464/#token={policy.token}"
    )
    assert page_link(host="::1", port=9464, policy=EditPolicy()) == "http://[::1]:9464/"
