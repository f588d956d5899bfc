"""From an upload to stored assessments: ingest, the job queue (jobs), the worker, the assessor (the
detector's calls). May import fleet, settings, integrations, store, detector; never api or cli.
"""
