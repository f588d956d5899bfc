"""The hardening suite (issue 21): hostile uploads, identifiers, URLs and exports against a real
server on SQLite and PostgreSQL."""
