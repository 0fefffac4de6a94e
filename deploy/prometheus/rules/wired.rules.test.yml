# Unit tests of every alert in wired.rules.yml: `promtool test rules wired.rules.test.yml`.
# Each alert has a case where it fires and one where it stays quiet (often at the same time,
# on another instance or label). Series: 'a+bxN' is a, a+b, ... N more samples, one per
# interval; 'x' alone repeats a value.
rule_files:
  - wired.rules.yml

evaluation_interval: 1m

tests:
  # ------------------------------------------------------------ WiredExclusiveProviderOverloaded
  - name: a provider over capacity pages at once; unlimited providers never do
    interval: 1m
    input_series:
      - series: 'wired_provider_consumers{job="wired",instance="edge1",cell="c1",provider="gripper/GripServer"}'
        values: "1 1 2 2 1"
      - series: 'wired_provider_capacity{job="wired",instance="edge1",cell="c1",provider="gripper/GripServer"}'
        values: "1 1 1 1 1"
      # Unlimited: no capacity series, so any number of consumers is fine.
      - series: 'wired_provider_consumers{job="wired",instance="edge1",cell="c1",provider="plotter1/SyncServer"}'
        values: "5 5 5 5 5"
    alert_rule_test:
      - eval_time: 1m
        alertname: WiredExclusiveProviderOverloaded
        exp_alerts: []
      - eval_time: 2m
        alertname: WiredExclusiveProviderOverloaded
        exp_alerts:
          - exp_labels:
              severity: page
              job: wired
              instance: edge1
              cell: c1
              provider: gripper/GripServer
            exp_annotations:
              summary: "gripper/GripServer has 2 consumers, more than it serves"
              description: "Provider gripper/GripServer of cell c1 (edge1) is wired to 2 consumers, more than its capacity (MaxWirings or the spec's maxConsumers). Consumers may act on the same actor at once. Stop the machines concerned, then find who wired the extra consumer."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredexclusiveprovideroverloaded"
      - eval_time: 4m
        alertname: WiredExclusiveProviderOverloaded
        exp_alerts: []

  # ------------------------------------------------------------ WiredAbsent
  - name: no wired target at all is an absent daemon
    interval: 1m
    input_series:
      - series: 'up{job="node",instance="edge1"}'
        values: "1x10"
    alert_rule_test:
      - eval_time: 4m
        alertname: WiredAbsent
        exp_alerts: []
      - eval_time: 6m
        alertname: WiredAbsent
        exp_alerts:
          - exp_labels:
              severity: critical
              job: wired
            exp_annotations:
              summary: "wired is not scraped on "
              description: "Prometheus has no answer from the wired daemon  (cell ) for 5 minutes: the daemon is stopped, crashed, or its /metrics cannot be reached. The cell keeps its last wiring; nobody repairs drift."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredabsent"

  - name: a failing scrape is an absent daemon, a good one is not
    interval: 1m
    input_series:
      - series: 'up{job="wired",instance="edge1",cell="c1"}'
        values: "1 1 0x10"
      - series: 'up{job="wired",instance="edge2",cell="c2"}'
        values: "1x12"
    alert_rule_test:
      - eval_time: 3m
        alertname: WiredAbsent
        exp_alerts: []
      - eval_time: 8m
        alertname: WiredAbsent
        exp_alerts:
          - exp_labels:
              severity: critical
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "wired is not scraped on edge1"
              description: "Prometheus has no answer from the wired daemon edge1 (cell c1) for 5 minutes: the daemon is stopped, crashed, or its /metrics cannot be reached. The cell keeps its last wiring; nobody repairs drift."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredabsent"

  # ------------------------------------------------------------ WiredNotReady
  - name: a daemon that never became ready alerts after 5 minutes, a ready one does not
    interval: 1m
    input_series:
      - series: 'wired_ready{job="wired",instance="edge1",cell="c1"}'
        values: "0x10"
      - series: 'wired_ready{job="wired",instance="edge2",cell="c2"}'
        values: "0 0 1x8"
    alert_rule_test:
      - eval_time: 4m
        alertname: WiredNotReady
        exp_alerts: []
      - eval_time: 6m
        alertname: WiredNotReady
        exp_alerts:
          - exp_labels:
              severity: critical
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "wired on edge1 has not become ready"
              description: "The wired daemon edge1 (cell c1) runs but has not been ready for 5 minutes: it has no valid spec, or its first reconcile does not complete."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wirednotready"

  # ------------------------------------------------------------ WiredLastReconcileTooOld
  - name: a success timestamp that stops moving alerts, one that keeps up does not
    interval: 1m
    input_series:
      # Stuck at t=300 s from the 5th minute on.
      - series: 'wired_last_successful_reconcile_timestamp_seconds{job="wired",instance="edge1",cell="c1"}'
        values: "0+60x5 300x30"
      # Keeps up with time(): a success every minute.
      - series: 'wired_last_successful_reconcile_timestamp_seconds{job="wired",instance="edge2",cell="c2"}'
        values: "0+60x35"
    alert_rule_test:
      - eval_time: 15m
        alertname: WiredLastReconcileTooOld
        exp_alerts: []
      - eval_time: 26m
        alertname: WiredLastReconcileTooOld
        exp_alerts:
          - exp_labels:
              severity: critical
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "no successful reconcile on edge1 for 21m 0s"
              description: "The last reconcile pass of edge1 (cell c1) that succeeded was 21m 0s ago; passes run at least every resync interval (30 s by default). Every pass since has failed or none ran."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredlastreconciletooold"

  # ------------------------------------------------------------ WiredReconcileErrors
  - name: a third of the passes failing alerts after 10 minutes, all passing does not
    interval: 1m
    input_series:
      - series: 'wired_reconciles_total{job="wired",instance="edge1",cell="c1",result="success"}'
        values: "0+2x40"
      - series: 'wired_reconciles_total{job="wired",instance="edge1",cell="c1",result="error"}'
        values: "0x10 0+1x30"
      - series: 'wired_reconciles_total{job="wired",instance="edge1",cell="c1",result="partial"}'
        values: "0x40"
      - series: 'wired_reconciles_total{job="wired",instance="edge2",cell="c2",result="success"}'
        values: "0+2x40"
      - series: 'wired_reconciles_total{job="wired",instance="edge2",cell="c2",result="error"}'
        values: "0x40"
      - series: 'wired_reconciles_total{job="wired",instance="edge2",cell="c2",result="partial"}'
        values: "0x40"
    alert_rule_test:
      - eval_time: 9m
        alertname: WiredReconcileErrors
        exp_alerts: []
      - eval_time: 30m
        alertname: WiredReconcileErrors
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "33.33% of reconciles fail on edge1"
              description: "33.33% of the reconcile passes of edge1 (cell c1) over the last 10 minutes ended in error or partly failed, for 10 minutes. `wired status` names the wires and the reasons."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredreconcileerrors"

  # ------------------------------------------------------------ WiredPermanentWiringFailure
  - name: one permanent refusal alerts for 15 minutes; successful calls never do
    interval: 1m
    input_series:
      - series: 'wired_wiring_calls_total{job="wired",instance="edge1",cell="c1",method="SetWiring",result="permanent"}'
        values: "0x5 1x30"
      - series: 'wired_wiring_calls_total{job="wired",instance="edge1",cell="c1",method="SetWiring",result="ok"}'
        values: "0+3x35"
      - series: 'wired_wiring_calls_total{job="wired",instance="edge1",cell="c1",method="ClearWiring",result="retryable"}'
        values: "0+1x35"
    alert_rule_test:
      - eval_time: 4m
        alertname: WiredPermanentWiringFailure
        exp_alerts: []
      - eval_time: 10m
        alertname: WiredPermanentWiringFailure
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
              method: SetWiring
              result: permanent
            exp_annotations:
              summary: "SetWiring refused permanently on edge1"
              description: "A server of cell c1 refused SetWiring from edge1 with a permanent error in the last 15 minutes. wired does not retry it: the spec or the machine must change."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredpermanentwiringfailure"
      - eval_time: 30m
        alertname: WiredPermanentWiringFailure
        exp_alerts: []

  # ------------------------------------------------------------ WiredSpecRejected
  - name: a rejected file alerts until it loads again; a daemon started on a bad file alerts too
    interval: 1m
    input_series:
      # edge1: running on generation 1, an edit rejected at minute 6 and never fixed.
      - series: 'wired_spec_rejected{job="wired",instance="edge1",cell="c1"}'
        values: "0x5 1x30"
      # edge2: started on a bad file, never had a spec.
      - series: 'wired_spec_rejected{job="wired",instance="edge2",cell="c2"}'
        values: "1x35"
      # edge4: an edit rejected at minute 6, fixed at minute 12.
      - series: 'wired_spec_rejected{job="wired",instance="edge4",cell="c4"}'
        values: "0x5 1x6 0x24"
    alert_rule_test:
      - eval_time: 10m
        alertname: WiredSpecRejected
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "the spec file of edge1 was rejected"
              description: "wired on edge1 (cell c1) could not load its spec file; it goes on with the last good spec (if any). `wired validate` names the errors with line and column."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"
          - exp_labels:
              severity: warning
              job: wired
              instance: edge2
              cell: c2
            exp_annotations:
              summary: "the spec file of edge2 was rejected"
              description: "wired on edge2 (cell c2) could not load its spec file; it goes on with the last good spec (if any). `wired validate` names the errors with line and column."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"
          - exp_labels:
              severity: warning
              job: wired
              instance: edge4
              cell: c4
            exp_annotations:
              summary: "the spec file of edge4 was rejected"
              description: "wired on edge4 (cell c4) could not load its spec file; it goes on with the last good spec (if any). `wired validate` names the errors with line and column."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"
      - eval_time: 30m
        alertname: WiredSpecRejected
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "the spec file of edge1 was rejected"
              description: "wired on edge1 (cell c1) could not load its spec file; it goes on with the last good spec (if any). `wired validate` names the errors with line and column."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"
          - exp_labels:
              severity: warning
              job: wired
              instance: edge2
              cell: c2
            exp_annotations:
              summary: "the spec file of edge2 was rejected"
              description: "wired on edge2 (cell c2) could not load its spec file; it goes on with the last good spec (if any). `wired validate` names the errors with line and column."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecrejected"

  - name: accepted edits raise the generation and alert nothing
    interval: 1m
    input_series:
      - series: 'wired_spec_rejected{job="wired",instance="edge3",cell="c3"}'
        values: "0x35"
      - series: 'wired_spec_generation{job="wired",instance="edge3",cell="c3"}'
        values: "1x5 2x10 3x20"
    alert_rule_test:
      - eval_time: 10m
        alertname: WiredSpecRejected
        exp_alerts: []
      - eval_time: 30m
        alertname: WiredSpecRejected
        exp_alerts: []

  # ------------------------------------------------------------ WiredServerDown
  - name: a server down for 2 minutes alerts, one that answers does not
    interval: 1m
    input_series:
      - series: 'wired_server_up{job="wired",instance="edge1",cell="c1",server="gripper"}'
        values: "1 1 0x10"
      - series: 'wired_server_up{job="wired",instance="edge1",cell="c1",server="robot"}'
        values: "1x12"
      # plotter9 is suspended in the spec and switched off: down, but no alert.
      - series: 'wired_server_up{job="wired",instance="edge1",cell="c1",server="plotter9"}'
        values: "0x12"
      - series: 'wired_server_suspended{job="wired",instance="edge1",cell="c1",server="plotter9"}'
        values: "1x12"
      - series: 'wired_server_suspended{job="wired",instance="edge1",cell="c1",server="gripper"}'
        values: "0x12"
    alert_rule_test:
      - eval_time: 3m
        alertname: WiredServerDown
        exp_alerts: []
      - eval_time: 5m
        alertname: WiredServerDown
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
              server: gripper
            exp_annotations:
              summary: "OPC UA server gripper is down"
              description: "wired on edge1 (cell c1) cannot reach the OPC UA server gripper for 2 minutes. Its wires are neither checked nor repaired until it answers again."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredserverdown"

  # ------------------------------------------------------------ WiredServerIdentityMismatch
  - name: a server that is another machine for a minute alerts; the right one does not
    interval: 1m
    input_series:
      - series: 'wired_server_identity_mismatch{job="wired",instance="edge1",cell="c1",server="plotter1"}'
        values: "0 0 1x10"
      - series: 'wired_server_identity_mismatch{job="wired",instance="edge1",cell="c1",server="plotter3"}'
        values: "0x12"
    alert_rule_test:
      - eval_time: 2m
        alertname: WiredServerIdentityMismatch
        exp_alerts: []
      - eval_time: 4m
        alertname: WiredServerIdentityMismatch
        exp_alerts:
          - exp_labels:
              severity: critical
              job: wired
              instance: edge1
              cell: c1
              server: plotter1
            exp_annotations:
              summary: "the server at plotter1's endpoint is another machine"
              description: "wired on edge1 (cell c1) finds a server at the endpoint of plotter1 that says it is another machine than the applicationUri the spec pins. Nothing of it is called or rewired until the endpoint or the pin is right."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredserveridentitymismatch"

  - name: a discovery server silent for five minutes alerts; one that answers does not
    interval: 1m
    input_series:
      - series: 'wired_discovery_server_up{job="wired",instance="edge1",cell="c1",url="opc.tcp://lds:4840"}'
        values: "1 1 0x10"
      - series: 'wired_discovery_server_up{job="wired",instance="edge1",cell="c1",url="opc.tcp://lds2:4840"}'
        values: "1x12"
    alert_rule_test:
      - eval_time: 5m
        alertname: WiredDiscoveryServerDown
        exp_alerts: []
      - eval_time: 8m
        alertname: WiredDiscoveryServerDown
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
              url: "opc.tcp://lds:4840"
            exp_annotations:
              summary: "the discovery server opc.tcp://lds:4840 does not answer"
              description: "wired on edge1 (cell c1) gets no answer from the OPC UA discovery server opc.tcp://lds:4840. Servers found through it stay at their last endpoint; one that moves or restarts elsewhere is not followed until it answers."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wireddiscoveryserverdown"

  - name: a server placed nowhere for five minutes alerts; a placed one does not
    interval: 1m
    input_series:
      - series: 'wired_server_located{job="wired",instance="edge1",cell="c1",server="plotter1"}'
        values: "0x12"
      - series: 'wired_server_located{job="wired",instance="edge1",cell="c1",server="plotter2"}'
        values: "1x12"
    alert_rule_test:
      - eval_time: 3m
        alertname: WiredServerNotLocated
        exp_alerts: []
      - eval_time: 7m
        alertname: WiredServerNotLocated
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
              server: plotter1
            exp_annotations:
              summary: "plotter1 is found at no endpoint"
              description: "wired on edge1 (cell c1) cannot place plotter1: no discovery server lists its applicationUri, or two list it at different endpoints. Nothing of it is called or rewired until it is placed."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredservernotlocated"

  # ------------------------------------------------------------ WiredDriftPersists
  - name: drift that stays 10 minutes alerts; repaired, suspended, ungoverned and unreachable drift does not
    interval: 1m
    input_series:
      - series: 'wired_drift{job="wired",instance="edge1",cell="c1",kind="WrongWire"}'
        values: "0 0 1x20"
      - series: 'wired_drift{job="wired",instance="edge1",cell="c1",kind="MissingWire"}'
        values: "0 1 0x20"
      - series: 'wired_drift{job="wired",instance="edge1",cell="c1",kind="Suspended"}'
        values: "2x22"
      - series: 'wired_drift{job="wired",instance="edge1",cell="c1",kind="ServerUnreachable"}'
        values: "1x22"
      - series: 'wired_drift{job="wired",instance="edge1",cell="c1",kind="UngovernedWire"}'
        values: "3x22"
    alert_rule_test:
      - eval_time: 8m
        alertname: WiredDriftPersists
        exp_alerts: []
      - eval_time: 15m
        alertname: WiredDriftPersists
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
              kind: WrongWire
            exp_annotations:
              summary: "1 finding(s) of kind WrongWire for 10 minutes"
              description: "The wiring of cell c1 (edge1) has differed from the spec for 10 minutes: 1 finding(s) of kind WrongWire that the daemon has not repaired. `wired status` lists the wires concerned."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wireddriftpersists"

  # ------------------------------------------------------------ WiredEventLoopBlocked
  - name: a loop lagging for 5 minutes warns; a short stall does not
    interval: 1m
    input_series:
      - series: 'wired_event_loop_lag_seconds{job="wired",instance="edge1",cell="c1"}'
        values: "0.01 2 2 2 2 2 2 2"
      - series: 'wired_event_loop_lag_seconds{job="wired",instance="edge2",cell="c2"}'
        values: "0.01 3 3 0.01 0.01 0.01 0.01 0.01"
    alert_rule_test:
      - eval_time: 3m
        alertname: WiredEventLoopBlocked
        exp_alerts: []
      - eval_time: 7m
        alertname: WiredEventLoopBlocked
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "wired's event loop lags 2s on edge1"
              description: "The event loop of the wired daemon edge1 (cell c1) was delayed by more than 1 s in every 10 s window for 5 minutes. Repairs are slow and the systemd watchdog may restart the daemon. Check its CPU and the cell's size."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredeventloopblocked"

  # ------------------------------------------------------------ WiredNoLeader
  - name: no member leading for 30 s is critical; a short handover is not
    interval: 1m
    input_series:
      - series: 'wired_leader{job="wired",instance="edge1",cell="c1"}'
        values: "1 0 0 0 0"
      - series: 'wired_leader{job="wired",instance="edge2",cell="c1"}'
        values: "0 0 0 0 0"
      - series: 'wired_leader{job="wired",instance="edge3",cell="c2"}'
        values: "1 0 1 1 1"
      - series: 'wired_leader{job="wired",instance="edge4",cell="c2"}'
        values: "0 0 0 0 0"
    alert_rule_test:
      - eval_time: 1m
        alertname: WiredNoLeader
        exp_alerts: []
      - eval_time: 3m
        alertname: WiredNoLeader
        exp_alerts:
          - exp_labels:
              severity: critical
              cell: c1
            exp_annotations:
              summary: "no wired daemon leads cell c1"
              description: "The wired daemons of cell c1 run with high availability, and none of them has led for 30 seconds: nobody repairs drift. Check etcd (the Leader condition of /status says EtcdUnreachable or LeaseLost) and the daemons."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wirednoleader"

  # ------------------------------------------------------------ WiredSpecOutOfSync
  - name: a member's file differing from the cell's spec for 10 minutes warns; a short edit does not
    interval: 1m
    input_series:
      - series: 'wired_spec_in_sync{job="wired",instance="edge1",cell="c1"}'
        values: "1 0 0 0 0 0 0 0 0 0 0 0 0 0"
      - series: 'wired_spec_in_sync{job="wired",instance="edge2",cell="c1"}'
        values: "1 0 0 1 1 1 1 1 1 1 1 1 1 1"
    alert_rule_test:
      - eval_time: 5m
        alertname: WiredSpecOutOfSync
        exp_alerts: []
      - eval_time: 12m
        alertname: WiredSpecOutOfSync
        exp_alerts:
          - exp_labels:
              severity: warning
              job: wired
              instance: edge1
              cell: c1
            exp_annotations:
              summary: "the spec file of edge1 differs from the cell's spec"
              description: "The spec file of the wired member edge1 (cell c1) has differed from the cell's spec in etcd for 10 minutes. The cell follows etcd; `wired status` on that member gives both digests."
              runbook_url: "file:///usr/share/doc/wired/operations.md#wiredspecoutofsync"
