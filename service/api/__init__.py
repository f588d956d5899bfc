"""The HTTP API: the app, dependencies, API keys (auth), a router per resource (routes/), the bodies
(schemas/), CSV answers. May import pipeline, fleet, settings, integrations, store; cli imports it.
"""
