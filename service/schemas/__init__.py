"""Pydantic schemas shared by the CLI and the HTTP API (one module per resource)."""
