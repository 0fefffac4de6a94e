"""The control loop: work queue, reconcile passes, status and the daemon's run loop."""
