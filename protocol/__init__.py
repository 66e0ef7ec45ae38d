"""Shared vocabulary of every process: scenario, messages, keys, codec (no transport here)."""
