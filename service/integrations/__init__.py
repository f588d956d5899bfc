"""What the service hands to other systems: webhooks, their egress policy (webhook_targets), the
Prometheus metrics. May import store only.
"""
