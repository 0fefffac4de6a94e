"""deploy/kubernetes: the manifests against the Kubernetes schemas (kubernetes-validate, which
bundles them, so nothing is fetched) and their structure: one daemon per cell, probes on the
daemon's routes, a restricted Pod, a spec that validates, selectors that select."""

from __future__ import annotations

import subprocess
from pathlib import Path
from typing import Any

import pytest
from ruamel.yaml import YAML

from tests.deploy.artifacts import only
from tests.deploy.live import DEPLOY, REPO, Scrape, tool
from wired.cli import parser
from wired.spec import load_spec, load_spec_bytes

KUBERNETES = DEPLOY / "kubernetes"
KUSTOMIZATION = KUBERNETES / "kustomization.yaml"
# Kinds whose schema is not Kubernetes' own: the Prometheus Operator's CRD.
CUSTOM_KINDS = {"ServiceMonitor"}
# Kubernetes versions to validate against: the newest the tool knows, and an older one an
# edge cluster may still run (endPort in NetworkPolicy needs 1.25).
VERSIONS = (None, "1.28.0")


def manifests() -> dict[str, dict[str, Any]]:
    """kind -> the one manifest of that kind, from the files the kustomization lists."""
    listed = YAML(typ="safe").load(KUSTOMIZATION.read_text())["resources"]
    found: dict[str, dict[str, Any]] = {}
    for name in listed:
        for document in YAML(typ="safe").load_all((KUBERNETES / name).read_text()):
            assert document["kind"] not in found, document["kind"]
            found[document["kind"]] = document
    return found


def deployment() -> dict[str, Any]:
    """The Deployment."""
    return manifests()["Deployment"]


def pod() -> dict[str, Any]:
    """The Deployment's Pod spec."""
    spec: dict[str, Any] = deployment()["spec"]["template"]["spec"]
    return spec


def container() -> dict[str, Any]:
    """The wired container."""
    [wired] = pod()["containers"]
    assert isinstance(wired, dict)
    return wired


def run_args() -> Any:
    """The container's args parsed by wired's CLI (the image's ENTRYPOINT is wired)."""
    return parser().parse_args(container()["args"])


def test_kustomization_lists_every_manifest() -> None:
    """Every YAML file here is a resource of the kustomization, and each exists."""
    kustomization = YAML(typ="safe").load(KUSTOMIZATION.read_text())
    assert kustomization["kind"] == "Kustomization"
    files = {p.name for p in KUBERNETES.glob("*.yaml")} - {KUSTOMIZATION.name}
    assert set(kustomization["resources"]) == files
    assert kustomization["namespace"] == manifests()["Namespace"]["metadata"]["name"]


def test_every_manifest_has_api_version_kind_and_metadata() -> None:
    """apiVersion, kind, metadata.name and the app label on every manifest."""
    for kind, manifest in manifests().items():
        assert manifest["apiVersion"], kind
        assert manifest["metadata"]["name"], kind
        assert manifest["metadata"]["labels"]["app.kubernetes.io/name"] == "wired", kind


@pytest.mark.parametrize("version", VERSIONS, ids=lambda v: v or "newest")
def test_core_manifests_validate_against_the_kubernetes_schemas(version: str | None) -> None:
    """kubernetes-validate --strict accepts every manifest of Kubernetes' own kinds."""
    validate = tool("kubernetes-validate")
    if validate is None:
        pytest.skip("kubernetes-validate not installed (pip install kubernetes-validate)")
    listed = YAML(typ="safe").load(KUSTOMIZATION.read_text())["resources"]
    files = [
        str(KUBERNETES / name)
        for name in listed
        if YAML(typ="safe").load((KUBERNETES / name).read_text())["kind"] not in CUSTOM_KINDS
    ]
    command = [validate, "--strict", "--quiet", *files]
    if version is not None:
        command[1:1] = ["--kubernetes-version", version]
    result = subprocess.run(command, capture_output=True, text=True, timeout=120, check=False)
    assert result.returncode == 0, result.stdout + result.stderr
    assert "ERROR" not in result.stdout + result.stderr


def test_one_daemon_per_cell_replaced_not_rolled() -> None:
    """replicas 1 and Recreate: two daemons never wire the same cell at once."""
    spec = deployment()["spec"]
    assert spec["replicas"] == 1
    assert spec["strategy"] == {"type": "Recreate"}


def test_probes_ask_the_daemons_routes(live: Scrape) -> None:
    """Liveness on /healthz and readiness on /readyz, on the port wired listens on."""
    wired = container()
    [port] = wired["ports"]
    assert port["containerPort"] == run_args().port
    probes = {"livenessProbe": "/healthz", "readinessProbe": "/readyz"}
    for probe, path in probes.items():
        get = wired[probe]["httpGet"]
        assert get["path"] == path
        assert get["port"] == port["name"]
        assert live.routes[path] == 200


def test_args_run_the_mounted_spec_on_all_pod_addresses() -> None:
    """`wired run /etc/wired/wiring.yaml --host 0.0.0.0`: the file the ConfigMap mounts."""
    args = run_args()
    assert args.command == "run"
    assert args.host == "0.0.0.0"
    assert args.log_format == "json"
    mounts = {m["name"]: m for m in container()["volumeMounts"]}
    volumes = {v["name"]: v for v in pod()["volumes"]}
    spec_mount = mounts["spec"]
    assert spec_mount["mountPath"] == str(args.spec.parent) == "/etc/wired"
    assert spec_mount["readOnly"] is True
    assert "subPath" not in spec_mount  # a subPath mount never sees ConfigMap updates
    config_map = volumes["spec"]["configMap"]
    assert config_map["name"] == manifests()["ConfigMap"]["metadata"]["name"]
    assert [item["path"] for item in config_map["items"]] == [args.spec.name]
    assert mounts["tmp"]["mountPath"] == "/tmp"
    assert "emptyDir" in volumes["tmp"]


def test_pod_is_restricted() -> None:
    """Non-root (the image's uid), read-only root, no escalation, no capability, seccomp."""
    security = container()["securityContext"]
    assert security["runAsNonRoot"] is True
    assert security["readOnlyRootFilesystem"] is True
    assert security["allowPrivilegeEscalation"] is False
    assert security["capabilities"] == {"drop": ["ALL"]}
    assert security["seccompProfile"] == {"type": "RuntimeDefault"}
    pod_security = pod()["securityContext"]
    assert pod_security["runAsNonRoot"] is True
    assert pod_security["seccompProfile"] == {"type": "RuntimeDefault"}
    user, _, group = only("USER").partition(":")
    assert pod_security["runAsUser"] == int(user)
    assert pod_security["runAsGroup"] == int(group)
    assert pod()["automountServiceAccountToken"] is False
    namespace = manifests()["Namespace"]["metadata"]["labels"]
    assert namespace["pod-security.kubernetes.io/enforce"] == "restricted"


def test_container_has_requests_and_a_memory_limit() -> None:
    """CPU and memory requests, and a memory limit."""
    resources = container()["resources"]
    assert set(resources["requests"]) == {"cpu", "memory"}
    assert resources["limits"]["memory"]


def _spec_document() -> bytes:
    [text] = manifests()["ConfigMap"]["data"].values()
    return str(text).encode()


def test_config_map_spec_validates_and_wires_the_paper_cell() -> None:
    """The ConfigMap's spec loads, with the same servers and wires as the demo's spec."""
    loaded = load_spec_bytes(_spec_document(), source="configmap.yaml")
    demo = load_spec(REPO / "config" / "factory-in-a-box.yaml")
    assert set(loaded.spec.servers) == set(demo.spec.servers)
    assert loaded.spec.wires == demo.spec.wires
    assert loaded.spec.metadata.name == demo.spec.metadata.name
    for name, server in loaded.spec.servers.items():
        port = server.endpoint.rsplit(":", 1)[1]
        assert demo.spec.servers[name].endpoint.endswith(f":{port}"), name
        assert "127.0.0.1" not in server.endpoint, "a Pod's loopback is not the cell"


def _selected(selector: dict[str, str], labels: dict[str, str]) -> bool:
    return all(labels.get(key) == value for key, value in selector.items())


def test_service_selects_the_pod_and_its_metrics_port() -> None:
    """The Service's selector matches the Pod's labels; its port targets the named port."""
    service = manifests()["Service"]
    labels = deployment()["spec"]["template"]["metadata"]["labels"]
    assert _selected(service["spec"]["selector"], labels)
    assert _selected(deployment()["spec"]["selector"]["matchLabels"], labels)
    [port] = service["spec"]["ports"]
    assert port["targetPort"] == container()["ports"][0]["name"]
    assert port["port"] == run_args().port


def test_service_monitor_scrapes_the_service_with_a_cell_label() -> None:
    """The ServiceMonitor selects the Service, in its namespace, on its port, and adds cell."""
    monitor = manifests()["ServiceMonitor"]
    service = manifests()["Service"]
    assert monitor["apiVersion"] == "monitoring.coreos.com/v1"
    assert _selected(monitor["spec"]["selector"]["matchLabels"], service["metadata"]["labels"])
    namespace = YAML(typ="safe").load(KUSTOMIZATION.read_text())["namespace"]
    assert monitor["spec"]["namespaceSelector"]["matchNames"] == [namespace]
    [endpoint] = monitor["spec"]["endpoints"]
    assert endpoint["port"] == service["spec"]["ports"][0]["name"]
    assert endpoint["path"] == "/metrics"
    assert any(r["targetLabel"] == "cell" for r in endpoint["relabelings"])


def test_network_policy_lets_the_daemon_reach_every_server_of_the_spec() -> None:
    """The NetworkPolicy applies to the Pod and its egress ports cover each spec endpoint."""
    policy = manifests()["NetworkPolicy"]["spec"]
    labels = deployment()["spec"]["template"]["metadata"]["labels"]
    assert _selected(policy["podSelector"]["matchLabels"], labels)
    ranges = [
        (port["port"], port.get("endPort", port["port"]))
        for rule in policy["egress"]
        for port in rule["ports"]
        if port["protocol"] == "TCP"
    ]
    loaded = load_spec_bytes(_spec_document(), source="configmap.yaml")
    for server in loaded.spec.servers.values():
        port = int(server.endpoint.rsplit(":", 1)[1])
        assert any(low <= port <= high for low, high in ranges), server.endpoint


def test_manifests_are_plain_yaml_files(tmp_path: Path) -> None:
    """Each file parses on its own (kubectl apply -f works without kustomize too)."""
    for path in KUBERNETES.glob("*.yaml"):
        documents = list(YAML(typ="safe").load_all(path.read_text()))
        assert documents, path
        assert all(isinstance(d, dict) for d in documents), path
