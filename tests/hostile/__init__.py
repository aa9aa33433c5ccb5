"""Hostile-input tests (issue 13): attacks as separate processes on loopback, outcomes asserted."""
