# Alerts on the wired daemon of a production cell. Every alert has a runbook section in
# docs/operations.md (the anchor after '#'); the link points at the copy installed with the
# daemon (/usr/share/doc/wired). A plant with a documentation site rewrites that prefix.
#
# Severity: "page" wakes someone now (the cell may crash); "critical" is for the shift, within
# the hour (nobody keeps the wiring right); "warning" is for working hours.
#
# Checked in CI: `promtool check rules` and `promtool test rules wired.rules.test.yml`, which
# has a firing and a quiet case for every alert (tests/deploy/test_prometheus.py).
groups:
  - name: wired
    rules:
      - alert: WiredExclusiveProviderOverloaded
        # Two consumers on a provider that serves one: the machines may fight over it (two
        # robots on one gripper). Page at once: no "for", the next scrape may be too late.
        expr: wired_provider_consumers > wired_provider_capacity
        for: 0m
        labels:
          severity: page
        annotations:
          summary: "{{ $labels.provider }} has {{ $value }} consumers, more than it serves"
          description: >-
            Provider {{ $labels.provider }} of cell {{ $labels.cell }} ({{ $labels.instance }})
            is wired to {{ $value }} consumers, more than its capacity
            (MaxWirings or the spec's maxConsumers). Consumers may act on the same actor at
            once. Stop the machines concerned, then find who wired the extra consumer.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredexclusiveprovideroverloaded"

      - alert: WiredAbsent
        # No target at all (the job vanished from service discovery) or a failed scrape.
        expr: absent(up{job="wired"}) or up{job="wired"} == 0
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "wired is not scraped on {{ $labels.instance }}"
          description: >-
            Prometheus has no answer from the wired daemon {{ $labels.instance }}
            (cell {{ $labels.cell }}) for 5 minutes: the daemon is stopped, crashed, or its
            /metrics cannot be reached. The cell keeps its last wiring; nobody repairs drift.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredabsent"

      - alert: WiredNotReady
        # Ready = a valid spec and a first discovery. Not ready for minutes: no valid spec
        # was ever loaded, or the first discovery does not finish.
        expr: wired_ready == 0
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "wired on {{ $labels.instance }} has not become ready"
          description: >-
            The wired daemon {{ $labels.instance }} (cell {{ $labels.cell }}) runs but has
            not been ready for 5 minutes: it has no valid spec, or its first reconcile does
            not complete.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wirednotready"

      - alert: WiredLastReconcileTooOld
        # 0 before the first success counts as too old too: "for" covers the start.
        expr: time() - wired_last_successful_reconcile_timestamp_seconds > 900
        for: 5m
        labels:
          severity: critical
        annotations:
          summary: "no successful reconcile on {{ $labels.instance }} for {{ $value | humanizeDuration }}"
          description: >-
            The last reconcile pass of {{ $labels.instance }} (cell {{ $labels.cell }}) that
            succeeded was {{ $value | humanizeDuration }} ago; passes run at least every
            resync interval (30 s by default). Every pass since has failed or none ran.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredlastreconciletooold"

      - alert: WiredReconcileErrors
        # More than a quarter of the passes of the last 10 minutes failed in part or whole.
        expr: >-
          sum without (result) (rate(wired_reconciles_total{result=~"error|partial"}[10m]))
          / sum without (result) (rate(wired_reconciles_total[10m]))
          > 0.25
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $value | humanizePercentage }} of reconciles fail on {{ $labels.instance }}"
          description: >-
            {{ $value | humanizePercentage }} of the reconcile passes of {{ $labels.instance }}
            (cell {{ $labels.cell }}) over the last 10 minutes ended in error or partly
            failed, for 10 minutes. `wired status` names the wires and the reasons.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredreconcileerrors"

      - alert: WiredPermanentWiringFailure
        # A permanent refusal (type mismatch, unknown node, access denied) is not retried:
        # it waits for people, so one is enough.
        expr: increase(wired_wiring_calls_total{result="permanent"}[15m]) > 0
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.method }} refused permanently on {{ $labels.instance }}"
          description: >-
            A server of cell {{ $labels.cell }} refused {{ $labels.method }} from
            {{ $labels.instance }} with a permanent error in the last 15 minutes. wired does
            not retry it: the spec or the machine must change.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredpermanentwiringfailure"

      - alert: WiredSpecRejected
        # A rejected edit keeps the last good spec in force, so nothing breaks, but the change
        # someone made is not applied. The gauge is 1 from the rejection until the file loads
        # again (or is put back as it was), also for a daemon that started on a bad file.
        expr: wired_spec_rejected == 1
        for: 0m
        labels:
          severity: warning
        annotations:
          summary: "the spec file of {{ $labels.instance }} was rejected"
          description: >-
            wired on {{ $labels.instance }} (cell {{ $labels.cell }}) could not load its spec
            file; it goes on with the last good spec (if any). `wired validate` names the
            errors with line and column.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"

      - alert: WiredServerDown
        # A server suspended in the spec is switched off on purpose: no alert for it.
        expr: wired_server_up == 0 unless on(job, instance, server) wired_server_suspended == 1
        for: 2m
        labels:
          severity: warning
        annotations:
          summary: "OPC UA server {{ $labels.server }} is down"
          description: >-
            wired on {{ $labels.instance }} (cell {{ $labels.cell }}) cannot reach the OPC UA
            server {{ $labels.server }} for 2 minutes. Its wires are neither checked nor
            repaired until it answers again.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredserverdown"

      - alert: WiredServerIdentityMismatch
        # The spec pins the server's applicationUri and another server answers there.
        expr: wired_server_identity_mismatch == 1
        for: 1m
        labels:
          severity: critical
        annotations:
          summary: "the server at {{ $labels.server }}'s endpoint is another machine"
          description: >-
            wired on {{ $labels.instance }} (cell {{ $labels.cell }}) finds a server at the
            endpoint of {{ $labels.server }} that says it is another machine than the
            applicationUri the spec pins. Nothing of it is called or rewired until the
            endpoint or the pin is right.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredserveridentitymismatch"

      - alert: WiredDiscoveryServerDown
        # A discovery server of the spec does not answer FindServers. The machines found
        # through it stay where they were last found; a machine that moves is not followed.
        expr: wired_discovery_server_up == 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "the discovery server {{ $labels.url }} does not answer"
          description: >-
            wired on {{ $labels.instance }} (cell {{ $labels.cell }}) gets no answer from the
            OPC UA discovery server {{ $labels.url }}. Servers found through it stay at their
            last endpoint; one that moves or restarts elsewhere is not followed until it answers.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wireddiscoveryserverdown"

      - alert: WiredServerNotLocated
        # A server the spec names by applicationUri only is placed at no endpoint.
        expr: wired_server_located == 0
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "{{ $labels.server }} is found at no endpoint"
          description: >-
            wired on {{ $labels.instance }} (cell {{ $labels.cell }}) cannot place
            {{ $labels.server }}: no discovery server lists its applicationUri, or two list it
            at different endpoints. Nothing of it is called or rewired until it is placed.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredservernotlocated"

      - alert: WiredDriftPersists
        # Repairable drift is gone within seconds; what stays needs people. Suspended wires
        # and wires the spec does not name (prune off) are left alone on purpose, and an
        # unreachable server has its own alert.
        expr: wired_drift{kind!~"Suspended|UngovernedWire|ServerUnreachable"} > 0
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "{{ $value }} finding(s) of kind {{ $labels.kind }} for 10 minutes"
          description: >-
            The wiring of cell {{ $labels.cell }} ({{ $labels.instance }}) has differed from
            the spec for 10 minutes: {{ $value }} finding(s) of kind {{ $labels.kind }} that
            the daemon has not repaired. `wired status` lists the wires concerned.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wireddriftpersists"

      - alert: WiredEventLoopBlocked
        # The daemon's event loop is delayed by more than a second for 5 minutes: a
        # CPU-bound step (a huge spec or cell) starves its sessions, /healthz and the watchdog.
        expr: wired_event_loop_lag_seconds > 1
        for: 5m
        labels:
          severity: warning
        annotations:
          summary: "wired's event loop lags {{ $value | humanizeDuration }} on {{ $labels.instance }}"
          description: >-
            The event loop of the wired daemon {{ $labels.instance }} (cell {{ $labels.cell }})
            was delayed by more than 1 s in every 10 s window for 5 minutes. Repairs are slow
            and the systemd watchdog may restart the daemon. Check its CPU and the cell's size.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredeventloopblocked"

      - alert: WiredNoLeader
        # Daemons run with --ha-etcd for this cell, and none leads: nobody repairs the
        # wiring (the cell keeps its wires). Only such daemons export wired_leader.
        expr: sum by (cell) (wired_leader) == 0
        for: 30s
        labels:
          severity: critical
        annotations:
          summary: "no wired daemon leads cell {{ $labels.cell }}"
          description: >-
            The wired daemons of cell {{ $labels.cell }} run with high availability, and
            none of them has led for 30 seconds: nobody repairs drift. Check etcd (the
            Leader condition of /status says EtcdUnreachable or LeaseLost) and the daemons.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wirednoleader"

      - alert: WiredSpecOutOfSync
        # With --ha-etcd the cell follows the spec in etcd; a member whose file says
        # something else is not wrong now, but its next edit would propose that file whole.
        expr: wired_spec_in_sync == 0
        for: 10m
        labels:
          severity: warning
        annotations:
          summary: "the spec file of {{ $labels.instance }} differs from the cell's spec"
          description: >-
            The spec file of the wired member {{ $labels.instance }} (cell {{ $labels.cell }})
            has differed from the cell's spec in etcd for 10 minutes. The cell follows etcd;
            `wired status` on that member gives both digests.
          runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecoutofsync"
