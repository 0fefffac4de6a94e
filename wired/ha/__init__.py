"""Active/standby daemons: leader election, fencing and shared memory on etcd."""
