"""Telemetry and recordings: what a role logs to Rerun (files, a live viewer), the viewers
it spawns, and the merging of the roles' recordings. Imports the foundation and below."""
