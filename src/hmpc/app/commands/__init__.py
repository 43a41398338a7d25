"""Subcommands of ``hmpc`` beyond run/scenarios/schema, discovered by :mod:`hmpc.app.cli`."""
