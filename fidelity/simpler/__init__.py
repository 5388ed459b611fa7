"""Harness scripts that run in SIMPLER's own venv against a user's SimplerEnv install (no SIMPLER code here)."""
