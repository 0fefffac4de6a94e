"""Security: secured channels, certificates, users, and addresses never followed."""
