"""What the stored assessments say: alarms, a pass's report, vehicles and wheel histories (with the
field accuracy), the dashboard's data. May import integrations, store, detector; never pipeline.
"""
