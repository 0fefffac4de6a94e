# The secured variant of config/factory-in-a-box.yaml: every session SignAndEncrypt with
# Basic256Sha256, the daemon's own certificate, and a user holding the wiring role.
# Paths are relative to the working directory of `wired run` (the repository root). Make
# the PKI first:  wired certs pki --names input1,output1,plotter1,plotter2,plotter3,plotter4,turntable1,turntable2
# and put the password of user "wired" in pki/wired.password (one line, mode 0600).
# docs/security.md explains the threat model; tests/security/test_secured_daemon.py runs
# this file (endpoints and paths rewritten for the test's ephemeral cell).
apiVersion: wired/v1
kind: WiringSpec
metadata:
  name: factory-in-a-box-secured
  labels: {cell: factory-in-a-box, security: sign-and-encrypt}
servers:
  input1:
    endpoint: "opc.tcp://127.0.0.1:4840"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  output1:
    endpoint: "opc.tcp://127.0.0.1:4841"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  plotter1:
    endpoint: "opc.tcp://127.0.0.1:4842"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  plotter2:
    endpoint: "opc.tcp://127.0.0.1:4843"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  plotter3:
    endpoint: "opc.tcp://127.0.0.1:4844"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  plotter4:
    endpoint: "opc.tcp://127.0.0.1:4845"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  turntable1:
    endpoint: "opc.tcp://127.0.0.1:4846"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
  turntable2:
    endpoint: "opc.tcp://127.0.0.1:4847"
    security: {policy: Basic256Sha256, mode: SignAndEncrypt,
               certificate: pki/daemon/cert.pem, privateKey: pki/daemon/key.pem,
               trustList: pki/trusted}
    credentials: {username: wired, passwordFile: pki/wired.password}
wires:
  - {required: turntable1/WEST_CLIENT,  provided: input1/SyncServer}
  - {required: turntable1/NORTH_CLIENT, provided: plotter1/SyncServer}
  - {required: turntable1/SOUTH_CLIENT, provided: plotter2/SyncServer}
  - {required: turntable1/EAST_CLIENT,  provided: turntable2/WEST_SERVER}
  - {required: turntable2/WEST_CLIENT,  provided: turntable1/EAST_SERVER}
  - {required: turntable2/NORTH_CLIENT, provided: plotter3/SyncServer}
  - {required: turntable2/SOUTH_CLIENT, provided: plotter4/SyncServer}
  - {required: turntable2/EAST_CLIENT,  provided: output1/SyncServer}
policy:
  prune: true
  resync: 30s
